//! Ultrasonic data processing (thesis chapters 4 and 8).

pub mod confidence;
pub mod filter;
pub mod lag;
pub mod notch;
pub mod offset;
pub mod ranging;
pub mod regression;
