"""Benchmarks and experiments as plain functions; ``epsilon-gym bench TARGET`` runs them
(``epsilon_gym/cli/bench.py``). What each measures and how: docs/design/benchmarks.md."""
