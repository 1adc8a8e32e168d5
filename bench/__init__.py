"""ViSurf benchmarks (not tests): ``python -m bench SUITE --json OUT.json``."""
