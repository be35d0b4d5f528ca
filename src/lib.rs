//! arthro: reproducible finite-element studies of cartilage contact in the
//! hip and knee.
//!
//! The pipeline, one module per stage:
//! `language` (parse) → `study` (check, expand into cases) → `geometry` →
//! `mesh` → `fe` (solve) → `measure` → `claims`; `runner` keys, caches and
//! schedules the stages, `record` writes every run to MCAP, `report` renders
//! tables and files; `shared_fs` is how every file in a shared cache or
//! runs folder is written.

pub mod claims;
pub mod cli;
pub mod contact;
pub mod dea;
pub mod diagnosis;
pub mod fe;
pub mod geometry;
pub mod language;
pub mod measure;
pub mod mesh;
pub mod record;
pub mod report;
pub mod runner;
pub mod shared_fs;
pub mod specimen;
pub mod stage;
pub mod study;
