//! Loading a blob and running forward passes allocate nothing: a counting
//! global allocator wraps the system one, and the counter must not move while
//! cb-core works. (A plain `main`, not the test harness, so no other thread
//! allocates meanwhile.)

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    use cb_blob::random::{random_blob, random_observation, small_compressor};
    use cb_core::normalise::RewardNormaliser;

    let mut arch = small_compressor();
    arch.heads.policy_actions = Some(5);
    arch.heads.value_outputs = Some(2);
    let bytes = random_blob(arch, 1).unwrap().to_bytes().unwrap();
    let obs = random_observation(42 * 42, 2);
    let pixels: Vec<u8> = obs.iter().map(|&x| (x * 255.0) as u8).collect();
    let bad = bytes[..bytes.len() / 2].to_vec();
    let mut scratch = vec![0.0f32; 1 << 20];
    let calib: Vec<f32> = (0..16)
        .flat_map(|i| random_observation(42 * 42, 10 + i))
        .collect();
    let int8 = cb_blob::quantise::quantise(&random_blob(small_compressor(), 1).unwrap(), &calib)
        .unwrap()
        .to_bytes()
        .unwrap();
    let mut qscratch = vec![0i8; 1 << 20];

    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let model = cb_core::Model::from_bytes(&bytes).unwrap();
    let scratch = &mut scratch[..model.scratch_len()];
    let b1 = model.posterior(&obs[..], scratch).unwrap().bonus;
    let out = model.infer(&pixels[..], scratch).unwrap();
    let b2 = out.posterior.unwrap().bonus;
    let failed = cb_core::Model::from_bytes(&bad).is_err();
    let mut rn = RewardNormaliser::<1>::new(0.99).unwrap();
    rn.observe(&[b1]).unwrap();
    let r = rn.normalise(b2);
    let qmodel = cb_core::quant::QuantModel::from_bytes(&int8).unwrap();
    let qscratch = &mut qscratch[..qmodel.scratch_len()];
    let q1 = qmodel.bonus_f32(&obs[..], qscratch).unwrap();
    let q2 = qmodel.bonus_fixed(&pixels[..], qscratch).unwrap();
    let after = ALLOCATIONS.load(Ordering::SeqCst);

    assert!(failed && b1.is_finite() && b2.is_finite() && r.is_finite());
    assert!(q1.is_finite() && q2.to_f32().is_finite());
    assert_eq!(
        after - before,
        0,
        "cb-core allocated {} times",
        after - before
    );
    // The counter works: a Vec allocation is seen.
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > after && v.len() == 16);
    println!(
        "no_alloc: load + 2 forward passes + a rejected blob + reward normaliser + int8 load and both int8 bonuses: 0 allocations"
    );
}
