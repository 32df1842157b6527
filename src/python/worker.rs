//! The engine's own thread, for `Scene.step_async`: the steps started there run on it in the
//! order they were started, with no GIL at any point, while the Python thread reads and writes
//! USD (`python/skintouch/pipeline.py`). A step on a Python worker thread would not do: it
//! needs the GIL to start and to end, and the thread writing USD holds it for milliseconds.
//!
//! The scene sits behind a mutex that a step holds for its whole length, so every other call
//! on the scene (from the Python thread) waits for the step in flight, and sees the scene
//! after it. A step run on the calling thread ([`SharedScene::lock`]) is only run there once
//! no step started here is still queued, so steps always run in the order they were asked for.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex, MutexGuard};

use pyo3::exceptions::PyRuntimeError;
use pyo3::PyResult;

use crate::elastic_mesh::MeshStep as EngineStep;
use crate::math::{Affine, Point};
use crate::scene::Scene as EngineScene;

/// What a step started on the engine thread gives: its result, or the message of a panic.
pub(super) type Outcome = Result<crate::Result<Vec<EngineStep>>, String>;

type Job = Box<dyn FnOnce() + Send>;

/// One frame's inputs, owned (the Python arrays may not be read off the Python thread).
pub(super) struct StepInputs {
    pub dt_seconds: f32,
    pub mesh_points_world: Vec<Vec<Point>>,
    pub collider_to_world: Vec<Affine>,
    pub collider_points_local: Vec<Option<Vec<Point>>>,
}

/// A scene shared by the Python thread and the engine thread.
pub(super) struct SharedScene {
    scene: Arc<Mutex<EngineScene>>,
    /// The engine thread's queue; started by the first step started there.
    queue: Option<mpsc::Sender<Job>>,
    /// Steps started on the engine thread and not yet finished.
    queued: Arc<AtomicUsize>,
}

impl SharedScene {
    pub fn new(scene: EngineScene) -> Self {
        Self { scene: Arc::new(Mutex::new(scene)), queue: None, queued: Arc::new(AtomicUsize::new(0)) }
    }

    /// The scene, once no step holds it.
    pub fn lock(&self) -> PyResult<MutexGuard<'_, EngineScene>> {
        self.scene.lock().map_err(|_| {
            PyRuntimeError::new_err(
                "the engine stopped on an internal error in an earlier step; this scene cannot be \
                 used any more (please report it, with the shot)",
            )
        })
    }

    /// Whether a step started on the engine thread has not finished yet.
    pub fn busy(&self) -> bool {
        self.queued.load(Ordering::Acquire) > 0
    }

    /// Start a step on the engine thread, after those started before it: its outcome comes
    /// through the receiver.
    pub fn start(&mut self, inputs: StepInputs) -> PyResult<mpsc::Receiver<Outcome>> {
        let queue = match &self.queue {
            Some(queue) => queue.clone(),
            None => {
                let (queue, jobs) = mpsc::channel::<Job>();
                std::thread::Builder::new()
                    .name("skintouch-engine".into())
                    .spawn(move || jobs.into_iter().for_each(|job| job()))
                    .map_err(|e| PyRuntimeError::new_err(format!("cannot start the engine thread: {e}")))?;
                self.queue = Some(queue.clone());
                queue
            }
        };
        let (send, receive) = mpsc::sync_channel::<Outcome>(1);
        let (scene, queued) = (Arc::clone(&self.scene), Arc::clone(&self.queued));
        queued.fetch_add(1, Ordering::AcqRel);
        let job: Job = Box::new(move || {
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                let mut scene =
                    scene.lock().map_err(|_| "an earlier step stopped on an internal error".to_owned())?;
                Ok(scene.step(
                    inputs.dt_seconds,
                    &inputs.mesh_points_world,
                    &inputs.collider_to_world,
                    &inputs.collider_points_local,
                ))
            }))
            .unwrap_or_else(|panic| Err(panic_message(panic.as_ref()).to_owned()));
            queued.fetch_sub(1, Ordering::AcqRel);
            // The caller may have stopped waiting (it dropped its handle): nothing to tell.
            let _ = send.send(outcome);
        });
        queue.send(job).map_err(|_| PyRuntimeError::new_err("the engine thread has stopped"))?;
        Ok(receive)
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("a panic in the engine")
}
