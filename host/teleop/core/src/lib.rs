//! The teleoperation core shared by every camera-to-robot pipeline.
