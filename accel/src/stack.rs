//! Traversal stacks: the [`Stack`] trait the generic traversal ([`crate::traverse`])
//! pushes to and pops from, a fixed array ([`ArrayStack`]) for trees within a
//! structure's `STACK_SIZE`, and `Vec` for deeper (degenerate) trees.

/// A LIFO of traversal entries.
pub trait Stack<E> {
    fn push(&mut self, e: E);
    fn pop(&mut self) -> Option<E>;
}

/// A stack of at most `N` entries in a fixed array (zero-initialised). Pushing an
/// `N + 1`-th entry panics (index out of bounds): a structure sizes `N` by its own
/// depth bound, so this does not happen for the trees it builds.
pub struct ArrayStack<E, const N: usize> {
    a: [E; N],
    n: usize,
}

impl<E: Copy + Default, const N: usize> Default for ArrayStack<E, N> {
    #[inline(always)]
    fn default() -> Self {
        ArrayStack {
            a: [E::default(); N],
            n: 0,
        }
    }
}

impl<E: Copy, const N: usize> Stack<E> for ArrayStack<E, N> {
    #[inline(always)]
    fn push(&mut self, e: E) {
        self.a[self.n] = e;
        self.n += 1;
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<E> {
        self.n = self.n.checked_sub(1)?;
        Some(self.a[self.n])
    }
}

impl<E> Stack<E> for Vec<E> {
    #[inline(always)]
    fn push(&mut self, e: E) {
        Vec::push(self, e)
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<E> {
        Vec::pop(self)
    }
}
