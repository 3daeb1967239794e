//! DARE / CARE solvers (to be written).
