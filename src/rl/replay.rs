//! [`ReplayBuffer`]: a ring of transitions stored as struct-of-arrays `f32`, filled N at a
//! time from a batched env and sampled uniformly.
//!
//! A transition is `(obs, action, reward, next_obs, terminated)`. `next_obs` is the
//! observation the step led to, before any autoreset. Only `terminated` stops bootstrapping:
//! a truncated episode (time limit) is stored like any other step, so its target still
//! includes `γ·Q(next_obs, ·)`.

use anyhow::{Result, bail};
use burn::store::burn_pack::Tensor as PackTensor;
use rand::Rng;
use rand_pcg::Pcg64Mcg;

use super::checkpoint::{Reader, float_entry, floats};

#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    obs_dim: usize,
    act_dim: usize,
    capacity: usize,
    /// `[capacity, obs_dim]`
    obs: Vec<f32>,
    /// `[capacity, act_dim]`, in the agent's normalised action space `[-1, 1]`.
    action: Vec<f32>,
    /// `[capacity]`
    reward: Vec<f32>,
    /// `[capacity, obs_dim]`
    next_obs: Vec<f32>,
    /// `[capacity]`: `0` where the episode terminated, `1` otherwise (the bootstrap mask).
    not_terminated: Vec<f32>,
    /// Next slot to write.
    head: usize,
    /// Number of valid transitions, at most `capacity`.
    len: usize,
    /// Transitions written so far (a checkpoint's load counts as a whole buffer), for copies
    /// elsewhere to tell which rows are new ([`super::td3::DeviceReplay`]).
    written: u64,
}

/// Equal contents and ring position; how many transitions were written on the way does not
/// matter (a buffer loaded from a checkpoint equals the one that wrote it).
impl PartialEq for ReplayBuffer {
    fn eq(&self, other: &Self) -> bool {
        (self.obs_dim, self.act_dim, self.capacity, self.head, self.len) == (other.obs_dim, other.act_dim, other.capacity, other.head, other.len)
            && (&self.obs, &self.action, &self.reward, &self.next_obs, &self.not_terminated)
                == (&other.obs, &other.action, &other.reward, &other.next_obs, &other.not_terminated)
    }
}

impl ReplayBuffer {
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        assert!(capacity > 0, "a replay buffer needs room for at least one transition");
        Self {
            obs_dim,
            act_dim,
            capacity,
            obs: vec![0.0; capacity * obs_dim],
            action: vec![0.0; capacity * act_dim],
            reward: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            not_terminated: vec![0.0; capacity],
            head: 0,
            len: 0,
            written: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Appends N transitions, overwriting the oldest once full. Shapes: `obs`, `next_obs`
    /// `[N, obs_dim]`; `action` `[N, act_dim]`; `reward`, `terminated` `[N]`.
    pub fn push(&mut self, obs: &[f32], action: &[f32], reward: &[f32], next_obs: &[f32], terminated: &[bool]) {
        let (o, a, n) = (self.obs_dim, self.act_dim, reward.len());
        assert!(obs.len() == n * o && next_obs.len() == n * o && action.len() == n * a && terminated.len() == n, "push: inconsistent batch shapes");
        for i in 0..n {
            let h = self.head;
            self.obs[h * o..(h + 1) * o].copy_from_slice(&obs[i * o..(i + 1) * o]);
            self.action[h * a..(h + 1) * a].copy_from_slice(&action[i * a..(i + 1) * a]);
            self.reward[h] = reward[i];
            self.next_obs[h * o..(h + 1) * o].copy_from_slice(&next_obs[i * o..(i + 1) * o]);
            self.not_terminated[h] = if terminated[i] { 0.0 } else { 1.0 };
            self.head = (h + 1) % self.capacity;
        }
        self.len = (self.len + n).min(self.capacity);
        self.written += n as u64;
    }

    /// Transitions written so far.
    pub fn written(&self) -> u64 {
        self.written
    }

    /// The next slot to write (the oldest transition once full).
    pub fn head(&self) -> usize {
        self.head
    }

    /// Floats per row written by [`ReplayBuffer::write_row`]: `2·obs_dim + act_dim + 2`.
    pub fn row_width(&self) -> usize {
        2 * self.obs_dim + self.act_dim + 2
    }

    /// A uniformly drawn index of a stored transition.
    pub fn sample_index(&self, rng: &mut Pcg64Mcg) -> usize {
        assert!(self.len > 0, "cannot sample from an empty replay buffer");
        rng.random_range(0..self.len)
    }

    /// Its valid rows as the entries `{prefix}replay.obs`, `….action`, `….reward`,
    /// `….next_obs` and `….not_terminated` (a checkpoint keeps [`Self::head`] and
    /// [`Self::len`] in its JSON state).
    pub fn entries(&self, prefix: &str) -> Vec<PackTensor> {
        let (o, a, n) = (self.obs_dim, self.act_dim, self.len);
        let floats = |name: &str, v: &[f32], shape: Vec<usize>| float_entry(&format!("{prefix}replay.{name}"), v, shape);
        vec![
            floats("obs", &self.obs[..n * o], vec![n, o]),
            floats("action", &self.action[..n * a], vec![n, a]),
            floats("reward", &self.reward[..n], vec![n]),
            floats("next_obs", &self.next_obs[..n * o], vec![n, o]),
            floats("not_terminated", &self.not_terminated[..n], vec![n]),
        ]
    }

    /// Restores what [`Self::entries`] saved: `len` rows, next write at `head`.
    pub fn restore(&mut self, reader: &Reader, prefix: &str, len: usize, head: usize) -> Result<()> {
        let (o, a, n) = (self.obs_dim, self.act_dim, len);
        if n > self.capacity || head >= self.capacity {
            bail!("replay buffer state does not fit its capacity {}", self.capacity);
        }
        for (name, dst, len) in [
            ("obs", &mut self.obs, n * o),
            ("action", &mut self.action, n * a),
            ("reward", &mut self.reward, n),
            ("next_obs", &mut self.next_obs, n * o),
            ("not_terminated", &mut self.not_terminated, n),
        ] {
            dst[..len].copy_from_slice(&floats(reader, &format!("{prefix}replay.{name}"), len)?);
        }
        self.head = head;
        self.len = n;
        // Every row is new to a device copy.
        self.written += n as u64;
        Ok(())
    }

    /// Writes transition `i` as one row `[obs | action | reward | next_obs | not_terminated]`
    /// into `row` (length [`ReplayBuffer::row_width`]).
    pub fn write_row(&self, i: usize, row: &mut [f32]) {
        let (o, a) = (self.obs_dim, self.act_dim);
        let (obs, rest) = row.split_at_mut(o);
        let (action, rest) = rest.split_at_mut(a);
        let (reward, rest) = rest.split_at_mut(1);
        let (next_obs, not_terminated) = rest.split_at_mut(o);
        obs.copy_from_slice(&self.obs[i * o..(i + 1) * o]);
        action.copy_from_slice(&self.action[i * a..(i + 1) * a]);
        reward[0] = self.reward[i];
        next_obs.copy_from_slice(&self.next_obs[i * o..(i + 1) * o]);
        not_terminated[0] = self.not_terminated[i];
    }
}
