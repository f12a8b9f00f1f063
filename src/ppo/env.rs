//! The environment interface PPO trains on, a vector of environments
//! stepped in parallel, and the toy task that tells PPO's bugs from the
//! excavator task's difficulty.

use serde::Serialize;

/// What one step returns.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Transition {
    /// The observation after the step (before any reset).
    pub obs: Vec<f64>,
    /// The weighted reward the policy learns from.
    pub reward: f64,
    /// The reward's parts, in the order of [`Env::reward_parts`].
    pub parts: Vec<f64>,
    /// The episode reached a terminal state (its value is 0).
    pub terminated: bool,
    /// The episode was cut short (the step limit): its value is
    /// bootstrapped, a time limit is not a terminal state.
    pub truncated: bool,
}

/// An episodic task with continuous actions in [−1, 1].
pub trait Env: Send {
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// Action width.
    fn act_dim(&self) -> usize;
    /// Names of the reward's parts (each logged on its own).
    fn reward_parts(&self) -> Vec<&'static str>;
    /// Start an episode; deterministic for a seed.
    fn reset(&mut self, seed: u64) -> Result<Vec<f64>, super::PpoError>;
    /// Apply one action (each component clipped to [−1, 1]).
    fn step(&mut self, action: &[f64]) -> Result<Transition, super::PpoError>;
}

/// Environments stepped together, on `threads` persistent worker threads;
/// each keeps its own state, so the results do not depend on the thread
/// count.
pub struct VecEnv<E: Env> {
    envs: Vec<E>,
    /// The workers, which also run PPO's updates ([`VecEnv::install`]).
    pool: std::sync::Arc<rayon::ThreadPool>,
}

impl<E: Env> VecEnv<E> {
    /// Wrap `envs`, with a pool of `threads` (≥ 1) workers; an error if the
    /// threads cannot be started.
    pub fn new(envs: Vec<E>, threads: usize) -> Result<Self, super::PpoError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|i| format!("ppo-{i}"))
            .build()
            .map_err(|e| super::PpoError::Env(format!("cannot start PPO's threads: {e}")))?;
        Ok(Self {
            envs,
            pool: std::sync::Arc::new(pool),
        })
    }

    /// Run `f` on this vector's worker threads: work `f` splits with
    /// `rayon::join` (the update's actor and critic halves) then uses the
    /// same `threads` as the environments, no more.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }

    /// Run `f` on this vector with the calling thread one of its workers
    /// (the pool's): the steps `f` makes then hand environments to the
    /// other workers by work stealing, instead of waking the pool from
    /// outside and waiting for it at every step.
    pub fn on_workers<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R
    where
        E: Send,
    {
        let pool = std::sync::Arc::clone(&self.pool);
        pool.install(|| f(self))
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The first environment (for its dimensions and names).
    pub fn first(&self) -> Option<&E> {
        self.envs.first()
    }

    /// Reset every environment, environment `i` with `seeds[i]`.
    pub fn reset(&mut self, seeds: &[u64]) -> Result<Vec<Vec<f64>>, super::PpoError> {
        self.par_map(|e, i| e.reset(seeds[i]))
    }

    /// Reset environment `i` alone (its episode ended).
    pub fn reset_one(&mut self, i: usize, seed: u64) -> Result<Vec<f64>, super::PpoError> {
        match self.envs.get_mut(i) {
            Some(e) => e.reset(seed),
            None => Err(super::PpoError::Env(format!("no environment {i}"))),
        }
    }

    /// Step environment `i` with `actions[i]`. An environment that panics
    /// panics the caller (rayon passes the panic on).
    pub fn step(&mut self, actions: &[Vec<f64>]) -> Result<Vec<Transition>, super::PpoError> {
        self.par_map(|e, i| e.step(&actions[i]))
    }

    /// Run `f` on every environment on the workers, one environment per
    /// task (an idle worker takes the next: steps differ in cost with the
    /// contacts they meet); the results in environment order.
    fn par_map<T: Send>(
        &mut self,
        f: impl Fn(&mut E, usize) -> Result<T, super::PpoError> + Sync,
    ) -> Result<Vec<T>, super::PpoError> {
        use rayon::prelude::*;
        let envs = &mut self.envs;
        let results: Vec<Result<T, _>> = self.pool.install(|| {
            envs.par_iter_mut()
                .with_max_len(1)
                .enumerate()
                .map(|(i, e)| f(e, i))
                .collect()
        });
        // Every environment stepped; the first failure in environment
        // order is the one reported, whichever thread met it first.
        results.into_iter().collect()
    }
}

/// The toy task: a point in the plane moved by the action (a velocity),
/// rewarded by −distance to a target drawn per episode; solved when the
/// policy ends its episodes near the target.
#[derive(Debug, Clone)]
pub struct PointReach {
    pos: [f64; 2],
    target: [f64; 2],
    steps: usize,
    /// Episode length, steps.
    pub max_steps: usize,
}

impl PointReach {
    /// Episodes of `max_steps` steps.
    pub fn new(max_steps: usize) -> Self {
        Self {
            pos: [0.0; 2],
            target: [0.0; 2],
            steps: 0,
            max_steps,
        }
    }

    /// Distance from the point to the target.
    pub fn distance(&self) -> f64 {
        ((self.pos[0] - self.target[0]).powi(2) + (self.pos[1] - self.target[1]).powi(2)).sqrt()
    }

    fn obs(&self) -> Vec<f64> {
        vec![
            self.pos[0],
            self.pos[1],
            self.target[0] - self.pos[0],
            self.target[1] - self.pos[1],
        ]
    }
}

impl Env for PointReach {
    fn obs_dim(&self) -> usize {
        4
    }

    fn act_dim(&self) -> usize {
        2
    }

    fn reward_parts(&self) -> Vec<&'static str> {
        vec!["distance"]
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f64>, super::PpoError> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        self.pos = [0.0; 2];
        self.target = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        self.steps = 0;
        Ok(self.obs())
    }

    fn step(&mut self, action: &[f64]) -> Result<Transition, super::PpoError> {
        for (p, a) in self.pos.iter_mut().zip(action) {
            *p += 0.1 * a.clamp(-1.0, 1.0);
        }
        self.steps += 1;
        let reward = -self.distance();
        Ok(Transition {
            obs: self.obs(),
            reward,
            parts: vec![reward],
            terminated: false,
            truncated: self.steps >= self.max_steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_workers_runs_on_the_pool_and_steps_every_environment() {
        let envs = (0..4).map(|_| PointReach::new(5)).collect();
        let mut v = VecEnv::new(envs, 2).expect("a pool of two");
        let (on_pool, steps) = v.on_workers(|v| {
            let on_pool = rayon::current_thread_index().is_some();
            let seeds = [1, 2, 3, 4];
            v.reset(&seeds).expect("reset");
            let steps = v.step(&vec![vec![0.5, -0.5]; 4]).expect("step");
            (on_pool, steps)
        });
        assert!(on_pool, "the closure runs on one of the pool's threads");
        assert_eq!(steps.len(), 4);
        // Each environment moved by its own action from the origin.
        for s in &steps {
            assert_eq!(&s.obs[..2], &[0.05, -0.05]);
        }
    }
}
