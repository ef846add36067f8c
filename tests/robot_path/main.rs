//! The robot path's system tests, one binary: the strategy through the MG400 plugin against
//! the fake controller (`scenes`), a controller that misbehaves (`hostile`), and signals to
//! the `tacpalm run` process (`signals`). Nothing but 127.0.0.1 is touched; these run in real
//! time (a few seconds each).

mod collect;
#[path = "../common/mod.rs"]
mod common;
mod hostile;
mod scenes;
mod signals;
mod support;
mod workflow;
