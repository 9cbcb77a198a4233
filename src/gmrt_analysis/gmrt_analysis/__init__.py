"""Analysis: frequency response, step metrics, seed-chapter reports, benchmarks, the mismatch doctor, and the gmrt command."""
