# Mirrors the README's commands. `just` is optional: `cargo install just` to get it.

# Run a shipped scenario (ellipse, station-keep, pool) or a scenario file; plots in out/NAME/.
sim NAME *ARGS:
    cargo run --release -- sim {{NAME}} {{ARGS}}

# The whole test suite, as CI runs it.
test:
    cargo test --workspace

# What CI runs: formatting, lints, tests.
ci:
    bash .ci/run

# Allocator timing per method (median and p99 of one step).
bench *ARGS:
    cargo run --release -- bench {{ARGS}}
