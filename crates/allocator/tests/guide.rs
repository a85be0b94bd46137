//! `docs/allocator.md`'s code is `examples/quick_start.rs` from its first `use` on, so that
//! the guide shows code that compiles (cargo builds the examples with the tests).

use std::path::Path;

#[test]
fn the_guide_shows_the_quick_start_example() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let read = |path: &Path| std::fs::read_to_string(path).expect("readable");
    let guide = read(&root.join("../../docs/allocator.md"));
    let example = read(&root.join("examples/quick_start.rs"));
    let blocks: Vec<&str> = guide
        .split("```rust\n")
        .skip(1)
        .map(|rest| rest.split("```").next().expect("a closed block"))
        .collect();
    assert_eq!(blocks.len(), 1, "the guide has one Rust block");
    let code = &example[example.find("use ").expect("the example has a `use`")..];
    assert_eq!(
        blocks[0], code,
        "docs/allocator.md's block and examples/quick_start.rs"
    );
}
