//! Study files and the input boundary.

pub mod input;
pub mod study;

pub use input::{InputError, InputLog};
pub use study::Study;
