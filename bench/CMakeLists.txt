# Benchmarks: run on demand (bench/run), never in ctest. Each prints its figures beside targets.
