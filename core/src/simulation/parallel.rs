//! The one pool of worker threads the engine runs independent simulations on: a cascade's
//! speeds, a population's rigs.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// Runs `work` on every item on up to `threads` scoped threads, the items taken in their
/// order, and returns the results in the items' order.
///
/// `arrived` is called on the calling thread as each result comes in, with the number done
/// so far (for progress); when it returns false the workers take no further item, and the
/// items never started are `None` in the answer.
pub fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    work: impl Fn(&T) -> R + Sync,
    mut arrived: impl FnMut(usize, &R) -> bool,
) -> Vec<Option<R>> {
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let results = Mutex::new((0..items.len()).map(|_| None).collect::<Vec<Option<R>>>());
    std::thread::scope(|scope| {
        let (sender, receiver) = mpsc::channel::<(usize, R)>();
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            let sender = sender.clone();
            let (next, stop, work) = (&next, &stop, &work);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(k) else { break };
                    if sender.send((k, work(item))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(sender);
        for (done, (k, result)) in receiver.into_iter().enumerate() {
            if !arrived(done + 1, &result) {
                stop.store(true, Ordering::Relaxed);
            }
            results.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(result);
        }
    });
    results.into_inner().unwrap_or_else(|e| e.into_inner())
}
