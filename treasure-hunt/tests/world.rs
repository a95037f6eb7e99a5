//! The Treasure Hunt world's rules, distraction onsets, determinism and
//! errors.

use treasure_hunt::{
    Action, BoxDistraction, Layout, Onset, StepInfo, VecWorld, WALL_VALUE, World, WorldConfig,
    WorldError,
};

/// The tests' board: 8 x 8 cells of 3 pixels (24 x 24), fixed here so the
/// tests do not move with the defaults.
fn board() -> WorldConfig {
    WorldConfig {
        grid: 8,
        cell_px: 3,
        ..WorldConfig::default()
    }
}

fn world(onset: Onset) -> World {
    World::new(WorldConfig { onset, ..board() }, 7).unwrap()
}

#[test]
fn walls_stop_the_agent_and_moves_change_cell() {
    let mut w = world(Onset::None);
    w.place([0, 0], [7, 7]).unwrap();
    w.step(Action::Up);
    w.step(Action::Left);
    assert_eq!(w.agent(), [0, 0]);
    w.step(Action::Down);
    w.step(Action::Right);
    assert_eq!(w.agent(), [1, 1]);
    w.step(Action::Stay);
    assert_eq!(w.agent(), [1, 1]);
}

#[test]
fn taking_the_item_pays_one_and_respawns_it_elsewhere() {
    let mut w = world(Onset::None);
    for _ in 0..50 {
        w.place([3, 3], [3, 4]).unwrap();
        assert_eq!(w.step(Action::Right).reward, 1.0);
        assert_ne!(w.item(), w.agent());
        assert!(w.item()[0] < 8 && w.item()[1] < 8);
    }
    w.place([3, 3], [5, 5]).unwrap();
    assert_eq!(w.step(Action::Right).reward, 0.0);
}

#[test]
fn episode_ends_at_the_step_limit_with_its_statistics() {
    let cfg = WorldConfig {
        episode_steps: 10,
        ..board()
    };
    let mut w = World::new(cfg, 1).unwrap();
    w.place([0, 0], [0, 1]).unwrap();
    let mut infos: Vec<StepInfo> = Vec::new();
    for a in [Action::Right; 10] {
        infos.push(w.step(a));
    }
    assert!(infos[..9].iter().all(|i| !i.done && i.episode.is_none()));
    let last = infos[9];
    assert!(last.done);
    let stats = last.episode.unwrap();
    assert_eq!(stats.length, 10);
    let total: f32 = infos.iter().map(|i| i.reward).sum();
    assert_eq!(stats.ret, total);
    assert!(stats.ret >= 1.0);
    // visited the eight cells of row 0
    assert!(
        (stats.coverage - 8.0 / 64.0).abs() < 1e-6,
        "{}",
        stats.coverage
    );
    assert_eq!(w.steps(), 0, "a new episode started");
}

#[test]
fn the_item_is_drawn_only_within_the_visibility_radius() {
    let mut w = world(Onset::None);
    let has_item = |obs: &[f32]| obs.iter().any(|&p| (p - 0.6).abs() < 1e-6);
    w.place([0, 0], [0, 2]).unwrap();
    assert!(w.item_visible());
    assert!(has_item(&w.frame()));
    w.place([0, 0], [2, 2]).unwrap(); // distance 2.83 > 2
    assert!(!w.item_visible());
    let obs = w.frame().to_vec();
    assert!(!has_item(&obs));
    // the agent's disc is always drawn: 5 pixels of a plus sign
    assert_eq!(obs.iter().filter(|&&p| p == 1.0).count(), 5);
    assert_eq!(obs.len(), 24 * 24);
}

#[test]
fn movement_onset_needs_k_still_steps_and_a_move_clears_it() {
    let mut w = world(Onset::Movement { still_steps: 3 });
    w.place([4, 4], [0, 0]).unwrap();
    assert!(!w.step(Action::Stay).distracted);
    assert!(!w.step(Action::Stay).distracted);
    assert!(w.step(Action::Stay).distracted);
    assert!(w.step(Action::Stay).distracted);
    assert!(!w.step(Action::Up).distracted);
    // walking into a wall counts as not moving
    w.place([0, 4], [7, 7]).unwrap();
    let flags: Vec<bool> = (0..3).map(|_| w.step(Action::Up).distracted).collect();
    assert_eq!(flags, [false, false, true]);
}

#[test]
fn location_onset_fires_near_every_corner_only() {
    let mut w = world(Onset::Location { radius: 1 });
    let mut hot = 0;
    for r in 0..8 {
        for c in 0..8 {
            w.place([r, c], if [r, c] == [4, 4] { [3, 3] } else { [4, 4] })
                .unwrap();
            let expect = (r <= 1 || r >= 6) && (c <= 1 || c >= 6);
            assert_eq!(w.is_distracted(), expect, "cell ({r}, {c})");
            hot += usize::from(expect);
        }
    }
    assert_eq!(hot, 16);
    w.place([0, 7], [4, 4]).unwrap();
    assert!(w.step(Action::Stay).distracted);
    assert!(!w.step(Action::Left).distracted || w.agent()[1] >= 6);
}

#[test]
fn default_location_onset_is_the_four_corner_cells() {
    let cfg = WorldConfig {
        onset: Onset::LOCATION,
        ..WorldConfig::default()
    };
    assert_eq!((cfg.grid, cfg.image_side()), (6, 24));
    let mut w = World::new(cfg, 1).unwrap();
    let mut hot = Vec::new();
    for r in 0..6 {
        for c in 0..6 {
            w.place([r, c], if [r, c] == [2, 2] { [3, 3] } else { [2, 2] })
                .unwrap();
            if w.is_distracted() {
                hot.push([r, c]);
            }
        }
    }
    assert_eq!(hot, [[0, 0], [0, 5], [5, 0], [5, 5]]);
}

#[test]
fn distracted_frames_carry_noise_boxes_clamped_to_the_unit_range() {
    let mut w = world(Onset::Bernoulli { p: 1.0 });
    w.place([4, 4], [0, 0]).unwrap();
    let a = w.frame().to_vec();
    assert_eq!(a, w.frame(), "a frame is drawn once");
    w.step(Action::Stay);
    let b = w.frame().to_vec();
    assert_ne!(a, b, "fresh boxes on every frame");
    assert!(a.iter().all(|p| (0.0..=1.0).contains(p)));
    let mut clean = world(Onset::Bernoulli { p: 0.0 });
    clean.place([4, 4], [0, 0]).unwrap();
    let c = clean.frame().to_vec();
    let differ = a.iter().zip(&c).filter(|(x, y)| x != y).count();
    // at least one 6x6 box, most of whose pixels moved
    assert!(differ > 10, "{differ} pixels differ");
    assert!(!clean.is_distracted());
    for _ in 0..100 {
        assert!(!clean.step(Action::Stay).distracted);
    }
}

#[test]
fn the_distraction_mask_covers_exactly_the_boxes() {
    let mut w = world(Onset::Bernoulli { p: 1.0 });
    let mut clean = world(Onset::Bernoulli { p: 0.0 });
    let len = board().obs_len();
    let mut mask = vec![true; len];
    for step in 0..20 {
        w.step(Action::ALL[step % 5]);
        clean.place(w.agent(), w.item()).unwrap();
        w.distraction_mask(&mut mask).unwrap();
        let (a, c) = (w.frame(), clean.frame());
        let masked = mask.iter().filter(|&&m| m).count();
        // 1-4 boxes of 6 x 6, possibly overlapping
        assert!((36..=4 * 36).contains(&masked), "{masked} masked");
        for i in 0..len {
            if a[i] != c[i] {
                assert!(mask[i], "pixel {i} changed outside the mask");
            }
        }
        let moved = (0..len).filter(|&i| mask[i] && a[i] != c[i]).count();
        // on the black background about half the noise is negative and
        // clamps back to 0, so about half the masked pixels change
        assert!(
            4 * moved > masked,
            "{moved} of {masked} masked pixels moved"
        );
    }
    clean.distraction_mask(&mut mask).unwrap();
    assert!(mask.iter().all(|&m| !m), "a clean frame has an empty mask");
    assert!(w.distraction_mask(&mut mask[1..]).is_err());
}

#[test]
fn bernoulli_onset_rate_matches_p() {
    let mut w = world(Onset::Bernoulli { p: 0.25 });
    let n = 20_000;
    let hits = (0..n).filter(|_| w.step(Action::Stay).distracted).count();
    let rate = hits as f64 / n as f64;
    assert!((rate - 0.25).abs() < 0.015, "rate {rate}");
}

fn rollout(mut v: VecWorld, steps: usize) -> (Vec<f32>, Vec<StepInfo>) {
    let (n, len) = (v.len(), v.obs_len());
    let mut obs = vec![0.0; n * len];
    let mut info = vec![StepInfo::default(); n];
    let mut all_obs = Vec::new();
    let mut all_info = Vec::new();
    for t in 0..steps {
        let actions: Vec<usize> = (0..n).map(|i| (i * 7 + t * 3) % 5).collect();
        v.step(&actions, &mut obs, &mut info).unwrap();
        all_obs.extend_from_slice(&obs);
        all_info.extend_from_slice(&info);
    }
    (all_obs, all_info)
}

#[test]
fn seeded_worlds_are_deterministic_with_and_without_threads() {
    let cfg = WorldConfig {
        onset: Onset::Bernoulli { p: 0.3 },
        episode_steps: 40,
        ..board()
    };
    let one = rollout(VecWorld::new(cfg, 5, 11, 1).unwrap(), 100);
    let again = rollout(VecWorld::new(cfg, 5, 11, 1).unwrap(), 100);
    let threaded = rollout(VecWorld::new(cfg, 5, 11, 2).unwrap(), 100);
    let other = rollout(VecWorld::new(cfg, 5, 12, 1).unwrap(), 100);
    assert_eq!(one, again);
    assert_eq!(one, threaded);
    assert_ne!(one.0, other.0);
    assert_eq!(one.1.iter().filter(|i| i.done).count(), 5 * 2);
}

#[test]
fn invalid_settings_and_inputs_are_errors() {
    let bad =
        |cfg: WorldConfig| matches!(World::new(cfg, 0), Err(WorldError::InvalidConfig { .. }));
    let d = board();
    assert!(bad(WorldConfig { grid: 1, ..d }));
    assert!(bad(WorldConfig { cell_px: 0, ..d }));
    assert!(bad(WorldConfig {
        visibility: f32::NAN,
        ..d
    }));
    assert!(bad(WorldConfig {
        episode_steps: 0,
        ..d
    }));
    assert!(bad(WorldConfig {
        onset: Onset::Movement { still_steps: 0 },
        ..d
    }));
    assert!(bad(WorldConfig {
        onset: Onset::Location { radius: 8 },
        ..d
    }));
    assert!(bad(WorldConfig {
        onset: Onset::Bernoulli { p: 1.5 },
        ..d
    }));
    let boxes = |b: BoxDistraction| WorldConfig { boxes: b, ..d };
    let b = BoxDistraction::default();
    assert!(bad(boxes(BoxDistraction { min_boxes: 0, ..b })));
    assert!(bad(boxes(BoxDistraction {
        min_boxes: 5,
        max_boxes: 4,
        ..b
    })));
    assert!(bad(boxes(BoxDistraction { size_px: 25, ..b })));
    assert!(bad(boxes(BoxDistraction { std: -1.0, ..b })));
    assert!(VecWorld::new(d, 0, 0, 1).is_err());
    assert!(VecWorld::new(d, 2, 0, 0).is_err());

    assert_eq!(
        Action::from_index(5),
        Err(WorldError::BadAction { index: 5 })
    );
    let mut w = World::new(d, 0).unwrap();
    assert!(matches!(
        w.render_into(&mut [0.0; 10]),
        Err(WorldError::WrongLength {
            expected: 576,
            found: 10,
            ..
        })
    ));
    assert!(matches!(
        w.place([8, 0], [0, 0]),
        Err(WorldError::OffBoard { .. })
    ));

    let mut v = VecWorld::new(d, 2, 0, 1).unwrap();
    let mut obs = vec![0.0; 2 * 576];
    let mut info = vec![StepInfo::default(); 2];
    let before: Vec<[u32; 2]> = v.worlds().iter().map(World::agent).collect();
    assert!(matches!(
        v.step(&[0, 9], &mut obs, &mut info),
        Err(WorldError::BadAction { index: 9 })
    ));
    let after: Vec<[u32; 2]> = v.worlds().iter().map(World::agent).collect();
    assert_eq!(before, after, "a rejected batch moves nobody");
    assert!(v.step(&[0], &mut obs, &mut info).is_err());
    assert!(v.step(&[0, 0], &mut obs[..10], &mut info).is_err());
}

#[test]
fn config_reads_from_toml_like_serde_with_defaults() {
    // serde round trip through JSON (the trainer reads TOML with the same derive)
    let cfg = WorldConfig {
        onset: Onset::LOCATION,
        ..WorldConfig::default()
    };
    let text = serde_json::to_string(&cfg).unwrap();
    let back: WorldConfig = serde_json::from_str(&text).unwrap();
    assert_eq!(cfg, back);
    let partial: WorldConfig = serde_json::from_str(r#"{"grid": 10}"#).unwrap();
    assert_eq!(partial.grid, 10);
    assert_eq!(partial.episode_steps, 3000);
    assert!(serde_json::from_str::<WorldConfig>(r#"{"gird": 10}"#).is_err());
}

#[test]
fn onset_names_parse_as_every_command_spells_them() {
    assert_eq!("none".parse::<Onset>(), Ok(Onset::None));
    assert_eq!("movement".parse::<Onset>(), Ok(Onset::MOVEMENT));
    assert_eq!("location".parse::<Onset>(), Ok(Onset::LOCATION));
    assert_eq!(
        "bernoulli:0.25".parse::<Onset>(),
        Ok(Onset::Bernoulli { p: 0.25 })
    );
    for bad in ["sideways", "bernoulli:2", "bernoulli:x", "Movement", ""] {
        assert!(bad.parse::<Onset>().is_err(), "{bad:?}");
    }
    for o in [Onset::None, Onset::MOVEMENT, Onset::LOCATION] {
        assert_eq!(o.name().parse::<Onset>(), Ok(o));
    }
}

fn rooms() -> WorldConfig {
    WorldConfig {
        grid: 9,
        layout: Layout::FourRooms,
        ..board()
    }
}

#[test]
fn four_rooms_have_walls_with_one_door_per_arm_that_block_and_are_drawn() {
    let cfg = rooms();
    // The cross at row and column 4, doors at 2 and 6 on each arm.
    let walls: Vec<[u32; 2]> = (0..9)
        .flat_map(|r| (0..9).map(move |c| [r, c]))
        .filter(|&c| cfg.is_wall(c))
        .collect();
    assert_eq!(walls.len(), 17 - 4);
    for door in [[4, 2], [4, 6], [2, 4], [6, 4]] {
        assert!(!cfg.is_wall(door), "{door:?}");
    }
    assert_eq!(cfg.free_cells(), 81 - 13);
    let mut w = World::new(cfg, 3).unwrap();
    // Against the wall at row 4: moving down stays; through the door passes.
    w.place([3, 0], [0, 8]).unwrap();
    let s = w.step(Action::Down);
    assert_eq!((w.agent(), s.agent), ([3, 0], [3, 0]));
    w.place([3, 2], [0, 8]).unwrap();
    w.step(Action::Down);
    assert_eq!(w.agent(), [4, 2]);
    // A wall cell is drawn as WALL_VALUE over the whole cell.
    let f = w.frame();
    let side = cfg.image_side();
    let px = cfg.cell_px as usize;
    assert!((0..px).all(|y| f[(4 * px + y) * side] == WALL_VALUE));
    // Episodes never put the agent or the item on a wall.
    for _ in 0..3000 {
        w.step(Action::Stay);
        assert!(!cfg.is_wall(w.agent()) && !cfg.is_wall(w.item()));
    }
    let mut agents = 0;
    for seed in 0..200 {
        let w = World::new(cfg, seed).unwrap();
        agents += usize::from(!cfg.is_wall(w.agent()) && !cfg.is_wall(w.item()));
    }
    assert_eq!(agents, 200);
    // Coverage counts free cells only.
    let w = World::new(cfg, 1).unwrap();
    assert!((w.coverage() - 1.0 / 68.0).abs() < 1e-6);
}

#[test]
fn items_appear_at_least_the_minimum_distance_away() {
    let cfg = WorldConfig {
        item_min_distance: 6,
        ..board()
    };
    let mut w = World::new(cfg, 5).unwrap();
    for _ in 0..50 {
        let a = w.agent();
        let it = w.item();
        // walk onto the item by placing it next to the agent and stepping
        let next = if a[1] < 7 {
            [a[0], a[1] + 1]
        } else {
            [a[0], a[1] - 1]
        };
        w.place(a, next).unwrap();
        let s = w.step(if a[1] < 7 {
            Action::Right
        } else {
            Action::Left
        });
        assert_eq!(s.reward, 1.0, "item at {it:?}");
        let (b, i) = (w.agent(), w.item());
        assert!(
            b[0].abs_diff(i[0]) + b[1].abs_diff(i[1]) >= 6,
            "{b:?} {i:?}"
        );
        assert_eq!(s.agent, b);
        assert_eq!(s.item_visible, w.item_visible());
    }
    // A distance no cell reaches is refused.
    let far = WorldConfig {
        item_min_distance: 15,
        ..board()
    };
    assert!(World::new(far, 0).is_err());
    let small = WorldConfig {
        grid: 4,
        layout: Layout::FourRooms,
        ..board()
    };
    assert!(World::new(small, 0).is_err());
}

#[test]
fn staggered_worlds_end_their_first_episodes_apart() {
    let cfg = WorldConfig {
        episode_steps: 40,
        ..board()
    };
    let mut v = VecWorld::new(cfg, 4, 9, 1).unwrap();
    v.stagger().unwrap();
    let steps: Vec<u32> = v.worlds().iter().map(|w| w.steps()).collect();
    assert_eq!(steps, [0, 10, 20, 30]);
    let (_, info) = rollout(v, 40);
    // Each copy ends once in 40 steps, each on its own step.
    let ends: Vec<usize> = info
        .iter()
        .enumerate()
        .filter(|(_, s)| s.done)
        .map(|(i, _)| i / 4)
        .collect();
    assert_eq!(ends, [9, 19, 29, 39]);
    let mut w = World::new(cfg, 0).unwrap();
    assert!(w.set_steps(40).is_err());
}
