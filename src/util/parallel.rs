//! A fallible map over a slice on scoped worker threads, in the slice's
//! order: the work queue of every command that runs independent jobs side
//! by side (evaluations, trials, training runs).
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// `job` on every item, `threads` at a time, the results in the items'
/// order. Items are handed out in order; after a job fails no new one
/// starts, the running ones finish, and the first failure in the items'
/// order is returned. One thread (or one item) runs on the caller's thread.
pub fn try_map<T: Sync, R: Send, E: Send>(items: &[T], threads: usize, job: impl Fn(&T) -> Result<R, E> + Sync) -> Result<Vec<R>, E> {
    if threads <= 1 || items.len() <= 1 {
        return items.iter().map(&job).collect();
    }
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<Option<Result<R, E>>>> = Mutex::new(items.iter().map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.min(items.len()) {
            scope.spawn(|| {
                while !failed.load(Ordering::SeqCst) {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(item) = items.get(i) else { break };
                    let r = job(item);
                    if r.is_err() {
                        failed.store(true, Ordering::SeqCst);
                    }
                    results.lock().unwrap_or_else(PoisonError::into_inner)[i] = Some(r);
                }
            });
        }
    });
    // An item never started comes after a failure (items go out in order), where collecting stops.
    let results = results.into_inner().unwrap_or_else(PoisonError::into_inner);
    results.into_iter().map(|r| r.expect("an item is left unstarted only after an earlier one failed")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_the_items_order_whatever_the_threads() {
        let items: Vec<u64> = (0..50).collect();
        for threads in [1, 2, 7, 100] {
            let out: Result<Vec<u64>, ()> = try_map(&items, threads, |&x| {
                std::thread::sleep(std::time::Duration::from_micros((50 - x) * 20));
                Ok(x * x)
            });
            assert_eq!(out.unwrap(), items.iter().map(|x| x * x).collect::<Vec<_>>(), "{threads} threads");
        }
    }

    #[test]
    fn the_first_failure_in_order_is_returned_and_no_new_job_starts_after_it() {
        let started = AtomicUsize::new(0);
        let items: Vec<usize> = (0..1000).collect();
        let out: Result<Vec<usize>, String> = try_map(&items, 4, |&i| {
            started.fetch_add(1, Ordering::SeqCst);
            if i == 3 || i == 5 {
                Err(format!("item {i}"))
            } else {
                std::thread::sleep(std::time::Duration::from_millis(1));
                Ok(i)
            }
        });
        assert_eq!(out.unwrap_err(), "item 3");
        // The four threads stop taking items once one fails: far fewer than all were started.
        assert!(started.load(Ordering::SeqCst) < 100, "{} started", started.load(Ordering::SeqCst));
        let serial: Result<Vec<usize>, String> = try_map(&items, 1, |&i| if i == 5 { Err(format!("item {i}")) } else { Ok(i) });
        assert_eq!(serial.unwrap_err(), "item 5");
    }
}
