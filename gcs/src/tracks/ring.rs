//! A fixed-capacity ring buffer: pushing into a full one drops the oldest item.

/// A ring buffer of at most `capacity` items; pushing into a full buffer drops the oldest.
#[derive(Debug, Clone)]
pub struct Ring<T> {
    items: Vec<T>,
    /// Index of the oldest item once the buffer has wrapped.
    head: usize,
    capacity: usize,
}

impl<T: Copy> Ring<T> {
    pub fn with_capacity(capacity: usize) -> Self {
        Self { items: Vec::with_capacity(capacity.max(1)), head: 0, capacity: capacity.max(1) }
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn push(&mut self, item: T) {
        if self.items.len() < self.capacity {
            self.items.push(item);
        } else {
            self.items[self.head] = item;
            self.head = (self.head + 1) % self.capacity;
        }
    }

    pub fn clear(&mut self) {
        self.items.clear();
        self.head = 0;
    }

    /// The `i`-th item, oldest first.
    pub fn get(&self, i: usize) -> Option<&T> {
        if i >= self.items.len() {
            return None;
        }
        let j = (self.head + i) % self.items.len();
        self.items.get(j)
    }

    pub fn last(&self) -> Option<&T> {
        self.items.len().checked_sub(1).and_then(|i| self.get(i))
    }

    pub fn last_mut(&mut self) -> Option<&mut T> {
        let n = self.items.len();
        if n == 0 {
            return None;
        }
        let j = (self.head + n - 1) % n;
        self.items.get_mut(j)
    }

    /// The items as two slices, oldest first (the second is empty until the buffer wraps).
    pub fn as_slices(&self) -> (&[T], &[T]) {
        let (newer, older) = self.items.split_at(self.head);
        (older, newer)
    }

    /// Oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &T> + '_ {
        let (a, b) = self.as_slices();
        a.iter().chain(b.iter())
    }

    /// The index (oldest first) of the first item for which `pred` is false, the items being
    /// partitioned (all `true` before all `false`), as [`slice::partition_point`].
    pub fn partition_point(&self, mut pred: impl FnMut(&T) -> bool) -> usize {
        let (a, b) = self.as_slices();
        let in_a = a.partition_point(&mut pred);
        if in_a < a.len() { in_a } else { a.len() + b.partition_point(pred) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_wraps_and_keeps_order() {
        let mut r = Ring::with_capacity(3);
        for i in 0..5 {
            r.push(i);
        }
        assert_eq!(r.len(), 3);
        assert_eq!(r.iter().copied().collect::<Vec<_>>(), vec![2, 3, 4]);
        assert_eq!(r.get(0), Some(&2));
        assert_eq!(r.last(), Some(&4));
        assert_eq!(r.partition_point(|&x| x < 4), 2);
        assert_eq!(r.partition_point(|&x| x < 3), 1);
        assert_eq!(r.partition_point(|&x| x < 9), 3);
    }
}
