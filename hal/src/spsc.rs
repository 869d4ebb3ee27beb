//! Lock-free single-producer / single-consumer hand-over between the RT thread and a non-RT
//! (ROS 2) thread, on `heapless::spsc`.
//!
//! [`channel`] allocates the queue once (at construction, never in the cyclic path) and
//! leaks it so both ends are `'static` and `Send`: one small fixed-size buffer per driver
//! instance for the life of the process. Enqueue and dequeue are wait-free.

pub use heapless::spsc::{Consumer, Producer, Queue};

/// Sending end of a [`channel`].
pub struct Tx<T: 'static>(Producer<'static, T>);
/// Receiving end of a [`channel`].
pub struct Rx<T: 'static>(Consumer<'static, T>);

impl<T> core::fmt::Debug for Tx<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Tx")
            .field("len", &self.0.len())
            .field("capacity", &self.0.capacity())
            .finish()
    }
}
impl<T> core::fmt::Debug for Rx<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Rx")
            .field("len", &self.0.len())
            .field("capacity", &self.0.capacity())
            .finish()
    }
}

impl<T> Tx<T> {
    /// Push `item`; when the queue is full it is handed back as `Err` (the caller counts it).
    pub fn enqueue(&mut self, item: T) -> Result<(), T> {
        self.0.enqueue(item)
    }
}

impl<T> Rx<T> {
    /// Pop the oldest item.
    pub fn dequeue(&mut self) -> Option<T> {
        self.0.dequeue()
    }
    /// Drain and keep only the newest item (latest-value semantics).
    pub fn latest(&mut self) -> Option<T> {
        let mut last = None;
        while let Some(x) = self.0.dequeue() {
            last = Some(x);
        }
        last
    }
}

/// A `'static` SPSC channel with room for `N - 1` items (heapless keeps one slot free).
pub fn channel<T, const N: usize>() -> (Tx<T>, Rx<T>) {
    let q: &'static mut Queue<T, N> = Box::leak(Box::new(Queue::new()));
    let (p, c) = q.split();
    (Tx(p), Rx(c))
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
        assert_eq!(c.latest(), Some(4));
        assert_eq!(c.latest(), None);
    }

    #[test]
    fn full_queue_returns_item() {
        let (mut p, _c) = channel::<u8, 2>();
        assert!(p.enqueue(1).is_ok());
        assert_eq!(p.enqueue(2), Err(2));
    }
}
