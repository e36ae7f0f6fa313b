//! The CNN in its own thread (`docs/teleop/highspeed.md` section 3.5): the high-speed hand
//! paper runs the CNN and the 1 kHz tracking as separate processes sharing their results
//! (Sec. 3 and 4.1.4). The worker takes a frame only when it is idle (the tracking loop offers
//! every frame and never blocks: the newest frame wins), computes the six points and sends them
//! back with the frame's index. With the paper's timing asked for, a result is held back until
//! a delay drawn from the delay model has passed since its frame was taken (when the compute
//! itself is faster), so the live loop sees the paper's 7.03 +- 1.46 ms.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use inhand_rng::Rng;

use crate::camera::Rendered;
use crate::cnn::CnnEngine;
use crate::delay::DelayModel;
use crate::track::CnnResult;

/// A result with its timing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorkerResult {
    pub result: CnnResult,
    /// The inference's own compute time, ms.
    pub compute_ms: f64,
    /// From taking the frame to sending the result, ms (at least the drawn delay with the
    /// paper's timing).
    pub total_ms: f64,
}

/// The CNN thread.
pub struct CnnWorker {
    jobs: Option<SyncSender<Rendered>>,
    results: Receiver<WorkerResult>,
    busy: Arc<AtomicBool>,
    handle: Option<JoinHandle<CnnEngine>>,
}

impl CnnWorker {
    /// Start the thread with `engine`; `paper_timing` holds the delay model and its seed.
    pub fn spawn(engine: CnnEngine, paper_timing: Option<(DelayModel, u64)>) -> CnnWorker {
        let (jobs, job_rx) = sync_channel::<Rendered>(1);
        let (res_tx, results) = sync_channel::<WorkerResult>(16);
        let busy = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&busy);
        let handle = std::thread::spawn(move || {
            let mut engine = engine;
            let mut timing = paper_timing.map(|(m, seed)| (m, Rng::new(seed)));
            while let Ok(r) = job_rx.recv() {
                let start = Instant::now();
                let points = engine.infer(&r);
                let compute_ms = start.elapsed().as_secs_f64() * 1e3;
                if let Some((model, rng)) = timing.as_mut() {
                    let wait = Duration::from_secs_f64(model.sample_ms(rng) / 1e3);
                    if let Some(rest) = wait.checked_sub(start.elapsed()) {
                        std::thread::sleep(rest);
                    }
                }
                let out = WorkerResult {
                    result: CnnResult {
                        frame_index: r.frame.index(),
                        points,
                    },
                    compute_ms,
                    total_ms: start.elapsed().as_secs_f64() * 1e3,
                };
                flag.store(false, Ordering::Release);
                if res_tx.send(out).is_err() {
                    break;
                }
            }
            engine
        });
        CnnWorker {
            jobs: Some(jobs),
            results,
            busy,
            handle: Some(handle),
        }
    }

    /// Offer a frame: taken (true) only when the worker is idle. Never blocks.
    pub fn offer(&self, r: &Rendered) -> bool {
        if self.busy.swap(true, Ordering::AcqRel) {
            return false;
        }
        let sent = match &self.jobs {
            Some(j) => j.try_send(r.clone()).is_ok(),
            None => false,
        };
        if !sent {
            self.busy.store(false, Ordering::Release);
        }
        sent
    }

    /// Whether a frame is being worked on.
    pub fn busy(&self) -> bool {
        self.busy.load(Ordering::Acquire)
    }

    /// The next finished result, if any. Never blocks.
    pub fn poll(&self) -> Option<WorkerResult> {
        self.results.try_recv().ok()
    }

    /// Wait at most `timeout` for the next result (the high-accuracy mode's wait).
    pub fn wait(&self, timeout: Duration) -> Option<WorkerResult> {
        self.results.recv_timeout(timeout).ok()
    }

    /// Stop the thread and get the engine back.
    pub fn finish(mut self) -> Option<CnnEngine> {
        self.jobs = None;
        self.handle.take().and_then(|h| h.join().ok())
    }
}

impl Drop for CnnWorker {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            // A panicked worker has nothing left to give back.
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraConfig, HighSpeedCamera};
    use crate::delay::DelayConfig;
    use crate::oracle::{CnnOracle, OracleConfig};
    use crate::sequence::Sequence;

    #[test]
    fn the_worker_answers_in_its_own_thread_and_takes_frames_only_when_idle() {
        let oracle = CnnOracle::new(OracleConfig::default(), 2);
        let mut cam = HighSpeedCamera::new(CameraConfig::default(), Sequence::Power, 2).unwrap();
        // A fixed 200 ms delay (long beside a shared machine's scheduling): shape 1 with a
        // negligible scale, no outliers.
        let model = DelayConfig {
            p_main: 1.0,
            shift_ms: 200.0,
            shape: 1.0,
            scale_ms: 1e-6,
            outlier_ms: [0.0, 0.0],
        }
        .validate()
        .unwrap();
        let worker = CnnWorker::spawn(CnnEngine::Oracle(oracle.clone()), Some((model, 1)));
        let (r0, r1, r2) = (cam.render(0), cam.render(1), cam.render(2));
        assert!(worker.offer(&r0));
        assert!(!worker.offer(&r1), "busy: the frame is not taken");
        let got = worker.wait(Duration::from_secs(5)).unwrap();
        assert_eq!(got.result.frame_index, 0);
        assert_eq!(got.result.points, oracle.infer(&r0.truth));
        assert!(
            got.total_ms >= 200.0 && got.compute_ms <= got.total_ms,
            "{got:?}"
        );
        assert!(worker.offer(&r2));
        assert_eq!(
            worker
                .wait(Duration::from_secs(5))
                .unwrap()
                .result
                .frame_index,
            2
        );
        assert!(worker.poll().is_none());
        assert!(matches!(worker.finish(), Some(CnnEngine::Oracle(_))));
    }
}
