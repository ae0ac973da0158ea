#![doc = include_str!("../README.md")]

pub use colony_cli as cli;
pub use colony_ecs as ecs;
pub use colony_kernel as kernel;
pub use colony_scenario as scenario;
