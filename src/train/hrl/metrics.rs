//! The hierarchy's rows of `metrics.csv` (the common columns, then per layer, then `p3`) and
//! its curves.

use anyhow::Result;
use serde::{Deserialize, Serialize};

use crate::render::chart::{Chart, Series};
use crate::train::metrics_file::MetricsTable;
use crate::train::{CsvRow, MetricsRow, learning_curves};

/// One layer's columns of a metrics row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayerRow {
    /// Transitions stored in the window (hindsight and penalty ones included).
    pub transitions: u64,
    #[serde(with = "crate::train::nan_as_null")]
    pub mean_reward: f64,
    #[serde(with = "crate::train::nan_as_null")]
    pub critic_loss: f64,
    #[serde(with = "crate::train::nan_as_null")]
    pub actor_loss: f64,
    pub updates_per_sec: f64,
    /// Whether hindsight transitions were still collected at the row's end.
    pub hindsight: bool,
}

/// A row of the hierarchy's `metrics.csv`: the common columns, then per layer, then `p3`
/// (its loss, and its precision and recall on the new samples before it learnt from them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HrlRow {
    pub common: MetricsRow,
    pub layers: [LayerRow; 3],
    #[serde(with = "crate::train::nan_as_null")]
    pub p3_loss: f64,
    #[serde(with = "crate::train::nan_as_null")]
    pub p3_precision: f64,
    #[serde(with = "crate::train::nan_as_null")]
    pub p3_recall: f64,
}

impl CsvRow for HrlRow {
    fn header() -> String {
        let layer = |k: usize| format!("l{k}_transitions,l{k}_mean_reward,l{k}_critic_loss,l{k}_actor_loss,l{k}_updates_per_sec,l{k}_hindsight");
        format!("{},{},{},{},p3_loss,p3_precision,p3_recall", MetricsRow::HEADER, layer(1), layer(2), layer(3))
    }

    fn csv(&self) -> String {
        let f = |x: f64| if x.is_finite() { format!("{x:.5}") } else { String::new() };
        let mut s = self.common.csv();
        for l in &self.layers {
            s += &format!(",{},{},{},{},{:.1},{}", l.transitions, f(l.mean_reward), f(l.critic_loss), f(l.actor_loss), l.updates_per_sec, l.hindsight as u8);
        }
        s + &format!(",{},{},{}", f(self.p3_loss), f(self.p3_precision), f(self.p3_recall))
    }
}

/// The rows of a hierarchy's `metrics.csv` (a column it lacks reads NaN, or 0 for counts).
pub fn read_rows(table: &MetricsTable) -> Result<Vec<HrlRow>> {
    let common = table.rows()?;
    let mut layers = Vec::new();
    for k in 1..=3 {
        let column = |name: &str| table.or_nan(&format!("l{k}_{name}"));
        let (transitions, reward, critic, actor) = (column("transitions")?, column("mean_reward")?, column("critic_loss")?, column("actor_loss")?);
        let (updates, hindsight) = (column("updates_per_sec")?, column("hindsight")?);
        let count = |x: f64| if x.is_finite() { x } else { 0.0 };
        layers.push(
            (0..table.len())
                .map(|i| LayerRow {
                    transitions: count(transitions[i]) as u64,
                    mean_reward: reward[i],
                    critic_loss: critic[i],
                    actor_loss: actor[i],
                    updates_per_sec: count(updates[i]),
                    hindsight: hindsight[i] == 1.0,
                })
                .collect::<Vec<_>>(),
        );
    }
    let (loss, precision, recall) = (table.or_nan("p3_loss")?, table.or_nan("p3_precision")?, table.or_nan("p3_recall")?);
    Ok(common
        .into_iter()
        .enumerate()
        .map(|(i, common)| HrlRow {
            common,
            layers: [0, 1, 2].map(|k| layers[k][i].clone()),
            p3_loss: loss[i],
            p3_precision: precision[i],
            p3_recall: recall[i],
        })
        .collect())
}

/// The common curves, then each layer's mean reward and critic loss (a layer that did not
/// learn, as the frozen lower layers of Fig. 4, has no line and no legend entry).
pub(crate) fn curves(title: &str, rows: &[HrlRow]) -> Vec<Chart> {
    let common: Vec<MetricsRow> = rows.iter().map(|r| r.common.clone()).collect();
    let mut charts = learning_curves(title, &common);
    let colors = [[30, 90, 220], [20, 160, 60], [220, 60, 30]];
    let per_layer = |name: &str, f: fn(&LayerRow) -> f64| Chart {
        title: format!("{title}: {name} per layer"),
        x_label: "env steps".into(),
        y_label: name.into(),
        series: (0..3)
            .map(|k| Series {
                name: format!("L{}", k + 1),
                color: colors[k],
                points: rows.iter().map(|r| (r.common.step as f64, f(&r.layers[k]))).filter(|p| p.1.is_finite()).collect(),
                dashed: false,
            })
            .filter(|s| !s.points.is_empty())
            .collect(),
        bands: Vec::new(),
        x_range: None,
    };
    charts.push(per_layer("mean reward per transition", |l| l.mean_reward));
    charts.push(per_layer("critic loss", |l| l.critic_loss));
    charts
}
