//! Lock-free single-producer / single-consumer hand-over between the RT thread and a non-RT
//! (ROS 2) thread, on `heapless::spsc`.
//!
//! [`channel`] allocates the queue once (at construction, never in the cyclic path) and
//! leaks it so both ends are `'static` and `Send`: one small fixed-size buffer per driver
//! instance for the life of the process. Enqueue and dequeue are wait-free.

pub use heapless::spsc::{Consumer, Producer, Queue};

/// A `'static` SPSC channel with room for `N - 1` items (heapless keeps one slot free).
pub fn channel<T, const N: usize>() -> (Producer<'static, T>, Consumer<'static, T>) {
    let q: &'static mut Queue<T, N> = Box::leak(Box::new(Queue::new()));
    q.split()
}

/// Push `item`; if the queue is full, drop the oldest item is not possible from the producer
/// side, so the new item is returned as `Err` and the caller counts it.
pub fn push<T>(p: &mut Producer<'static, T>, item: T) -> Result<(), T> {
    p.enqueue(item)
}

/// Drain the consumer and keep only the newest item (latest-value semantics).
pub fn latest<T>(c: &mut Consumer<'static, T>) -> Option<T> {
    let mut last = None;
    while let Some(x) = c.dequeue() {
        last = Some(x);
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latest_keeps_newest_and_threads_work() {
        let (mut p, mut c) = channel::<u32, 8>();
        let h = std::thread::spawn(move || {
            for i in 0..5 {
                while p.enqueue(i).is_err() {}
            }
        });
        h.join().unwrap();
        assert_eq!(latest(&mut c), Some(4));
        assert_eq!(latest(&mut c), None);
    }

    #[test]
    fn full_queue_returns_item() {
        let (mut p, _c) = channel::<u8, 2>();
        assert!(push(&mut p, 1).is_ok());
        assert_eq!(push(&mut p, 2), Err(2));
    }
}
