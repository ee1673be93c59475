pub use accel;
