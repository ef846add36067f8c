//! The newest-frame slot between a capture thread and the app: the thread overwrites, the
//! app takes; a frame the app was too slow for is dropped, never queued (no buffered lag).

use std::sync::{Arc, Mutex};

/// A single-value slot shared by a producer thread and a consumer.
#[derive(Debug)]
pub struct NewestSlot<T> {
    inner: Arc<Mutex<(u64, Option<T>)>>,
}

impl<T> Clone for NewestSlot<T> {
    fn clone(&self) -> Self {
        Self {
            inner: self.inner.clone(),
        }
    }
}

impl<T> Default for NewestSlot<T> {
    fn default() -> Self {
        Self {
            inner: Arc::new(Mutex::new((0, None))),
        }
    }
}

impl<T> NewestSlot<T> {
    /// Puts `value` in, replacing any value not yet taken; returns its sequence number (from 1).
    pub fn put(&self, value: T) -> u64 {
        let mut g = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        g.0 += 1;
        g.1 = Some(value);
        g.0
    }

    /// Takes the newest value and its sequence number, if one came since the last take.
    pub fn take(&self) -> Option<(u64, T)> {
        let mut g = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let seq = g.0;
        g.1.take().map(|v| (seq, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_newest_value_is_taken_and_only_once() {
        let slot = NewestSlot::default();
        assert_eq!(slot.take(), None);
        let producer = slot.clone();
        producer.put("a");
        producer.put("b");
        assert_eq!(slot.take(), Some((2, "b")));
        assert_eq!(slot.take(), None);
        producer.put("c");
        assert_eq!(slot.take(), Some((3, "c")));
    }
}
