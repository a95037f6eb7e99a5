//! A small worker pool for experiments: independent items handed out to a
//! fixed number of threads, stopping at the first error.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Run `work(i)` for every `i` in `0..n` on `jobs` threads (at least one).
/// After the first error no new item starts; that error is returned once
/// the running items have finished.
pub fn for_each<E: Send>(
    n: usize,
    jobs: usize,
    work: impl Fn(usize) -> Result<(), E> + Sync,
) -> Result<(), E> {
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let first_error: Mutex<Option<E>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            s.spawn(|| {
                while !failed.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    if let Err(e) = work(i) {
                        failed.store(true, Ordering::Relaxed);
                        let mut slot = first_error
                            .lock()
                            .unwrap_or_else(std::sync::PoisonError::into_inner);
                        slot.get_or_insert(e);
                    }
                }
            });
        }
    });
    match first_error
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
    {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_runs_once_and_the_first_error_stops_the_rest() {
        let seen = Mutex::new(Vec::new());
        for_each(50, 3, |i| {
            seen.lock().unwrap().push(i);
            Ok::<(), ()>(())
        })
        .unwrap();
        let mut v = seen.into_inner().unwrap();
        v.sort();
        assert_eq!(v, (0..50).collect::<Vec<_>>());
        let count = AtomicUsize::new(0);
        let r = for_each(1000, 1, |i| {
            count.fetch_add(1, Ordering::Relaxed);
            if i == 10 { Err(i) } else { Ok(()) }
        });
        assert_eq!(r, Err(10));
        assert_eq!(count.load(Ordering::Relaxed), 11);
        assert_eq!(for_each(0, 4, |_| Err::<(), _>(())), Ok(()));
    }
}
