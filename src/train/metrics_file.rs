//! A run's `metrics.csv` read back by column name, for the pictures drawn after training
//! (`hrlnav curves`, `hrlnav fig4`). An empty cell (a window in which no episode ended) reads
//! as NaN; a column the file lacks (an older run's) is absent rather than an error.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::train::MetricsRow;

/// The header and cells of one `metrics.csv`.
#[derive(Debug, Clone)]
pub struct MetricsTable {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl MetricsTable {
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut lines = text.lines();
        let header = lines.next().with_context(|| format!("{}: empty", path.display()))?.split(',').map(str::to_string).collect();
        let rows = lines.filter(|l| !l.is_empty()).map(|l| l.split(',').map(str::to_string).collect()).collect();
        Ok(Self { path: path.to_path_buf(), header, rows })
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The column `name` as numbers, or `None` where the file has no such column.
    pub fn column(&self, name: &str) -> Result<Option<Vec<f64>>> {
        let Some(c) = self.header.iter().position(|h| h == name) else { return Ok(None) };
        let mut values = Vec::with_capacity(self.rows.len());
        for (n, row) in self.rows.iter().enumerate() {
            let Some(cell) = row.get(c) else { bail!("{}: row {} is short", self.path.display(), n + 1) };
            values.push(if cell.is_empty() {
                f64::NAN
            } else {
                cell.parse().with_context(|| format!("{}: row {}: `{cell}` is not a number", self.path.display(), n + 1))?
            });
        }
        Ok(Some(values))
    }

    /// The column `name`; an error naming the file where it has none.
    pub fn require(&self, name: &str) -> Result<Vec<f64>> {
        self.column(name)?.with_context(|| format!("{}: no column `{name}`", self.path.display()))
    }

    /// The column `name`, NaN throughout where the file has none.
    pub fn or_nan(&self, name: &str) -> Result<Vec<f64>> {
        Ok(self.column(name)?.unwrap_or_else(|| vec![f64::NAN; self.rows.len()]))
    }

    /// The columns every trainer writes, as the rows they were written from (a column the file
    /// lacks reads NaN, or 0 for counts and seconds).
    pub fn rows(&self) -> Result<Vec<MetricsRow>> {
        let step = self.require("step")?;
        let rate = |name: &str| self.or_nan(name);
        let count = |name: &str| -> Result<Vec<f64>> { Ok(self.or_nan(name)?.into_iter().map(|x| if x.is_finite() { x } else { 0.0 }).collect()) };
        let (episodes, success, ret) = (count("episodes")?, rate("success_rate")?, rate("mean_return")?);
        let (collision, timeout) = (rate("collision_rate")?, rate("timeout_rate")?);
        let (critic, actor, bound) = (rate("critic_loss")?, rate("actor_loss")?, rate("max_geodesic")?);
        let (steps_per_sec, updates_per_sec, wall) = (count("env_steps_per_sec")?, count("updates_per_sec")?, count("wall_s")?);
        let (sim, encode, learn, plan) = (count("sim_s")?, count("encode_s")?, count("learn_s")?, count("plan_s")?);
        Ok((0..self.len())
            .map(|i| MetricsRow {
                step: step[i] as u64,
                episodes: episodes[i] as u64,
                success_rate: success[i],
                mean_return: ret[i],
                collision_rate: collision[i],
                timeout_rate: timeout[i],
                critic_loss: critic[i],
                actor_loss: actor[i],
                env_steps_per_sec: steps_per_sec[i],
                updates_per_sec: updates_per_sec[i],
                max_geodesic: bound[i].is_finite().then_some(bound[i] as f32),
                wall_s: wall[i],
                sim_s: sim[i],
                encode_s: encode[i],
                learn_s: learn[i],
                plan_s: plan[i],
            })
            .collect())
    }
}
