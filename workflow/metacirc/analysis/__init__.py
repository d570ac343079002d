"""Pure numerics on arrays, tables and callables (no files, no config sections): screening,
sensitivity indices, inverse problems, UQ, posterior sampling, identifiability, history
matching, the metamodels' test metrics and the shunt's outcomes."""
