//! The integration and verification tests, one module per file of
//! `tests/`, built as one test binary.
//!
//! Why one binary: `cargo test` runs test binaries one after another, so
//! a binary whose last test runs alone leaves the other cores idle, and
//! every binary links the whole library again. In one binary the test
//! harness keeps every core busy across all files, and the library is
//! linked once. A file of `tests/` that is not listed here is not built:
//! `architecture::every_test_file_is_in_the_suite` fails for it.
//!
//! Run one file's tests with a filter: `cargo test --release --test suite
//! golden::`.

mod common;

mod architecture;
mod calibrate;
mod check_limits;
mod cli;
mod clients;
mod contact_calculix;
mod contact_errors;
mod contact_force_control;
mod contact_hertz;
mod contact_indentation;
mod contact_patch;
mod contact_thin_layer;
mod dea_elastic_foundation;
mod dea_knee;
mod dea_vs_fe;
mod diagnosis_candidates;
mod diagnosis_fe;
mod diagnosis_measured;
mod diagnosis_planted;
mod fe_calculix;
mod fe_contribution;
mod fe_convergence;
mod fe_determinism;
mod fe_errors;
mod fe_locking;
mod fe_modulus_field;
mod fe_neo_hookean_closed_form;
mod fe_patch;
mod fe_rigid_coupling;
mod geometry_fits;
mod golden;
mod hip_fe_contact;
mod hip_hollow_bone;
mod hip_table2;
mod knee_fe_smoke;
mod knee_film;
mod knee_geometry;
mod knee_report;
mod language_errors;
mod language_fuzz;
mod measure_stage;
mod measured_fuzz;
mod mesh_quality;
mod population_claims;
mod reading_results;
mod regions;
mod runner_cache;
mod runs_shared;
mod sensor_model;
mod slurm;
mod solve_stage_block;
mod study_fields;
mod surface_hip;
mod surface_input;
mod tekscan_example;
mod tekscan_pads;
mod variants;
