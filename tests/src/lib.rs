//! Workspace-level integration tests live in `tests/tests/`; this library is
//! empty. They check the crates against each other: blobs written by the std
//! side and read by cb-core, through files and through postcard itself.
