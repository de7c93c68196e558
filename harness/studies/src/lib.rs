//! Studies made of many runs: the diagnosis of a measured record against a
//! scenario ([`diagnose`]) and the design sweep ([`sweep`]).

pub mod diagnose;
pub mod sweep;
