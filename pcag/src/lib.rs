//! The pcag command line as a library: argument parsing ([`cli`]), starting and supervising
//! the stage processes ([`supervisor`]), driving episodes and watching their progress
//! ([`episodes`]), and the run folder ([`report`]).

pub mod cli;
pub mod episodes;
pub mod map_export;
pub mod report;
pub mod supervisor;
