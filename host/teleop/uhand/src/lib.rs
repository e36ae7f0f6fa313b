//! The webcam-to-uHand pipeline.
