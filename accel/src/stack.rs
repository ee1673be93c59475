//! Traversal stacks: the [`Stack`] trait, storage for the entries the generic traversal
//! ([`crate::traverse`]) pushes and pops, implemented by a fixed array `[E; N]` (for
//! trees within a structure's `STACK_SIZE`) and by `Vec<E>` (deeper, degenerate trees).
//!
//! The traversal keeps the entry count itself, in a local: with the count inside a
//! stack struct, LLVM kept it in memory (a load and a store per push and pop).

/// Storage for a traversal's stack entries. The traversal holds the count `n`: it
/// pushes with `put(n, e)` and pops with `get(n - 1)`, so slots `0..n` are the stack.
pub trait Stack<E> {
    /// Stores entry `e` in slot `i`, the current count (a push).
    fn put(&mut self, i: usize, e: E);
    /// The entry in slot `i`, which `put` wrote.
    fn get(&self, i: usize) -> E;
}

/// A fixed stack of at most `N` entries. Pushing an `N + 1`-th entry panics (index out
/// of bounds): a structure sizes `N` by its own depth bound, so this does not happen for
/// the trees it builds.
impl<E: Copy, const N: usize> Stack<E> for [E; N] {
    #[inline(always)]
    fn put(&mut self, i: usize, e: E) {
        self[i] = e;
    }
    #[inline(always)]
    fn get(&self, i: usize) -> E {
        self[i]
    }
}

/// A stack that grows: slot `len()` is appended, lower slots are overwritten.
impl<E: Copy> Stack<E> for Vec<E> {
    #[inline(always)]
    fn put(&mut self, i: usize, e: E) {
        if i < self.len() {
            self[i] = e;
        } else {
            self.push(e);
        }
    }
    #[inline(always)]
    fn get(&self, i: usize) -> E {
        self[i]
    }
}
