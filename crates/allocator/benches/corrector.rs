//! Corrector benchmark (being written).

fn main() {}
