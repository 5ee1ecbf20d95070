//! Work spread over the machine's cores with a result that does not depend on them.

use std::sync::atomic::{AtomicUsize, Ordering};

/// `f` of every job, in the jobs' order, run on at most `max_workers` threads (and no more
/// than the machine's cores or the jobs), each taking the next job when it is done with one:
/// jobs that differ in cost by orders of magnitude still keep every core busy. Which worker
/// ran a job does not change its result, so the output is the same on any number of cores.
///
/// # Panics
/// If `f` panics on a job (the panic is re-raised here, with `what` in the message).
pub fn map_in_order<J: Sync, R: Send>(
    jobs: &[J],
    max_workers: usize,
    what: &str,
    f: impl Fn(&J) -> R + Sync,
) -> Vec<R> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let workers = cores.min(max_workers).clamp(1, jobs.len().max(1));
    if workers == 1 {
        return jobs.iter().map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let mut results: Vec<(usize, R)> = std::thread::scope(|sc| {
        let (f, next) = (&f, &next);
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                sc.spawn(move || {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(job) = jobs.get(i) else { break };
                        done.push((i, f(job)));
                    }
                    done
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|_| panic!("{what} panicked")))
            .collect()
    });
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

/// `f(k, chunk)` for the `k`-th chunk of `chunk_len` items of `data` (the last may be
/// shorter), every chunk once, on the machine's cores through [`map_in_order`]: a chunk whose
/// contents depend only on `k` comes out the same on any number of cores.
///
/// # Panics
/// If `chunk_len` is 0, or `f` panics (re-raised with `what` in the message).
pub fn for_chunks_mut<T: Send>(
    data: &mut [T],
    chunk_len: usize,
    what: &str,
    f: impl Fn(usize, &mut [T]) + Sync,
) {
    let chunks: Vec<std::sync::Mutex<Option<&mut [T]>>> =
        data.chunks_mut(chunk_len).map(|c| std::sync::Mutex::new(Some(c))).collect();
    let jobs: Vec<usize> = (0..chunks.len()).collect();
    map_in_order(&jobs, usize::MAX, what, |&k| {
        // Each chunk is taken by the one job of its index.
        let chunk = chunks[k].lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(chunk) = chunk {
            f(k, chunk);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_the_jobs_order_on_any_number_of_workers() {
        // Jobs of very different cost, so that the workers finish them out of order.
        let jobs: Vec<u64> = (0..40).map(|i| if i % 7 == 0 { 200_000 } else { i }).collect();
        let f = |&n: &u64| (0..n).fold(n, |a, x| a.wrapping_mul(31).wrapping_add(x));
        let want: Vec<u64> = jobs.iter().map(f).collect();
        for workers in [1, 2, 3, 8] {
            assert_eq!(map_in_order(&jobs, workers, "a test job", f), want, "{workers} workers");
        }
        assert!(map_in_order(&[] as &[u64], 4, "a test job", f).is_empty());
    }

    #[test]
    fn every_chunk_is_filled_once_by_its_index() {
        let mut data = vec![0usize; 103];
        for_chunks_mut(&mut data, 10, "a test chunk", |k, chunk| {
            for (i, x) in chunk.iter_mut().enumerate() {
                *x += k * 10 + i + 1;
            }
        });
        assert_eq!(data, (1..=103).collect::<Vec<_>>());
    }
}
