//! The 1 kHz pipeline of the high-speed hand paper ("Teleoperation of High-Speed Robot Hand with
//! High-Speed Finger Position Recognition and High-Accuracy Grasp Type Estimation"), described in
//! `docs/teleop/highspeed.md`: a 1000 fps mono camera, a CNN for the five fingertips and the palm
//! fused with per-finger ROI centroids every frame, polar features and a decision tree for the
//! grasp type, an 80-byte UDP datagram per frame, and a 1 kHz PD controller on a simulated
//! 10-DoF three-finger hand.

pub mod camera;
pub mod catch;
pub mod cnn;
pub mod cnn_dataset;
pub mod cnn_worker;
pub mod controller;
pub mod debounce;
pub mod delay;
pub mod features;
pub mod link;
pub mod oracle;
pub mod pipeline;
pub mod plant;
pub mod points;
pub mod sequence;
pub mod timeline;
pub mod track;
pub mod tree;
