//! Integration tests of the diagnosis: the paper's tables, labelling properties, the verdict
//! matrix, and the signal readers.

mod verdict_matrix;
