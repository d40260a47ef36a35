//! Every committed run config still loads: each `results/**/config.toml` of a trained agent
//! (walked recursively) and each agent config in `configs/` parses, validates against its
//! lidar, and the observation its features describe (`HrlSettings::layouts`, [`flat_layout`]) is as
//! wide as the input of the networks stored beside it in `policy.bpk`. Runs from before L3's
//! settings were grouped spell them flat (`hrl.l3_trail`, `[hrl.l3] hidden`): that spelling
//! still reads as the grouped one.

use std::path::{Path, PathBuf};

use burn::store::burn_pack::{Bytes, Reader};
use hrlnav::agent::features::flat_layout;
use hrlnav::sim::sensor::LidarSpec;
use hrlnav::train::{AgentKind, RunConfig};
use hrlnav::vae::TrainedVae;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `config.toml` under `dir`, recursively, sorted.
fn config_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            config_files(&path, out);
        } else if path.file_name().is_some_and(|n| n == "config.toml") {
            out.push(path);
        }
    }
}

/// The input width of the actor in entry `{prefix}nets` of a policy file: its first layer's
/// fan-in (weights `[k, fan_in, fan_out]`).
fn actor_input(policy: &Reader, prefix: &str) -> usize {
    let nets = Reader::from_bytes(Bytes::from_bytes_vec(policy.tensor_data(&format!("{prefix}nets")).unwrap())).unwrap();
    let tensors = nets.into_tensors().unwrap();
    let first = tensors.iter().find(|t| t.name.starts_with("actor.") && t.name.ends_with("layers.0.weight")).unwrap_or_else(|| {
        panic!("no first actor layer among {:?}", tensors.iter().map(|t| &t.name).collect::<Vec<_>>());
    });
    first.shape[1]
}

fn latent(dir: &Path, file: &str) -> usize {
    let device = burn::tensor::Device::flex();
    TrainedVae::from_bytes(&std::fs::read(dir.join(file)).unwrap(), &device, file).unwrap().config.latent
}

fn beams(cfg: &RunConfig) -> usize {
    LidarSpec::from_config(&cfg.sim.lidar).unwrap().beams as usize
}

#[test]
fn every_committed_run_config_loads_and_its_features_fit_its_policy() {
    let mut files = Vec::new();
    config_files(&root().join("results"), &mut files);
    let mut checked = 0;
    for path in files {
        let dir = path.parent().unwrap();
        // VAE runs keep their own config (no `agent`).
        if !std::fs::read_to_string(&path).unwrap().contains("agent = ") {
            continue;
        }
        let cfg = RunConfig::load(&path).unwrap_or_err(&path);
        // What a run saves of it reads back as the same agent.
        let again = RunConfig::from_toml_str(&cfg.to_toml().unwrap(), "saved").unwrap();
        assert_eq!(again.run.hrl.layouts(1, 1, 8), cfg.run.hrl.layouts(1, 1, 8), "{}", path.display());
        assert_eq!(again.run.agent, cfg.run.agent, "{}", path.display());
        match cfg.run.agent {
            AgentKind::Flat => assert_eq!((&again.run.flat, &again.run.collect, &again.run.td3), (&cfg.run.flat, &cfg.run.collect, &cfg.run.td3)),
            AgentKind::Hrl => {
                assert_eq!(again.run.hrl, cfg.run.hrl, "{}", path.display());
                let learners = |c: &RunConfig| c.run.hrl.learners().map(|l| l.td3(&c.run.td3));
                assert_eq!(learners(&again), learners(&cfg), "{}", path.display());
            }
        }
        // Fig. 4's runs keep their curves, not their weights (.gitignore): only their config is checked.
        if ["results/fig4", "results/fig4-fixed"].iter().any(|f| dir.starts_with(root().join(f))) {
            continue;
        }
        let policy = Reader::from_bytes(Bytes::from_bytes_vec(std::fs::read(dir.join("policy.bpk")).unwrap())).unwrap();
        match cfg.run.agent {
            AgentKind::Hrl => {
                let layouts = cfg.run.hrl.layouts(latent(dir, "encoder.bpk"), latent(dir, "encoder-near.bpk"), cfg.sim.grids.far.size as usize);
                for (layout, prefix) in layouts.iter().zip(["l1.", "l2.", "l3."]) {
                    layout.validate().unwrap();
                    layout.validate_sensor(beams(&cfg)).unwrap();
                    assert_eq!(layout.dim(), actor_input(&policy, prefix), "{} {prefix}", path.display());
                }
            }
            AgentKind::Flat => {
                let layout = flat_layout(latent(dir, "encoder.bpk"), cfg.run.flat.lidar_sectors, cfg.run.flat.lidar_range);
                layout.validate_sensor(beams(&cfg)).unwrap();
                assert_eq!(layout.dim(), actor_input(&policy, ""), "{}", path.display());
            }
        }
        checked += 1;
    }
    // results/ holds the flat agent's and the hierarchy's headline runs and their ablations.
    assert!(checked >= 20, "only {checked} run configs found");
}

trait UnwrapOrErr<T> {
    fn unwrap_or_err(self, path: &Path) -> T;
}

impl<T> UnwrapOrErr<T> for anyhow::Result<T> {
    fn unwrap_or_err(self, path: &Path) -> T {
        self.unwrap_or_else(|e| panic!("{}: {e:#}", path.display()))
    }
}

#[test]
fn every_agent_config_loads_and_its_features_are_the_knobs_it_sets() {
    let configs = root().join("configs");
    // (file, [L1, L2, L3] floats beside the latents) for the hierarchy, the flat agent's.
    let (rooms, mazes, paper) = ([3, 2 * 16 + 2, 16], [3, 16 + 2, 2 * 8 + 3], [3, 2, 0]);
    let hrl = [
        ("rooms-hrl.toml", rooms),
        ("rooms-hrl-fast.toml", rooms),
        ("rooms-hrl-gpu.toml", rooms),
        ("mazes-hrl.toml", mazes),
        ("mazes-hrl-fast.toml", mazes),
        ("rooms-hrl-paper.toml", paper),
        ("mazes-hrl-paper.toml", paper),
        ("mazes-hrl-paper-rooms-pick.toml", paper),
        ("rooms-hrl-paper-rooms-pick.toml", paper),
        ("mazes-hrl-paper-horizons.toml", paper),
        ("rooms-hrl-paper-mazes-pick.toml", paper),
        ("mazes-hrl-paper-mazes-pick.toml", paper),
        ("mazes-hrl-paper-window100.toml", paper),
        ("mazes-hrl-paper-goals40.toml", paper),
        ("rooms-hrl-paper-tol20.toml", paper),
        ("mazes-hrl-paper-tol20.toml", paper),
        ("rooms-hrl-paper-upd1.toml", paper),
        ("mazes-hrl-paper-upd1.toml", paper),
        ("rooms-hrl-paper-l2wide.toml", paper),
        ("mazes-hrl-paper-l2wide.toml", paper),
        ("rooms-hrl-paper-l2wide-upd1.toml", paper),
    ];
    for (file, dims) in hrl {
        let cfg = RunConfig::load(&configs.join(file)).unwrap_or_err(&configs.join(file));
        assert_eq!(cfg.run.agent, AgentKind::Hrl, "{file}");
        let layouts = cfg.run.hrl.layouts(0, 0, 0);
        layouts.iter().try_for_each(|l| l.validate_sensor(beams(&cfg))).unwrap();
        assert_eq!(layouts.each_ref().map(|l| l.dim()), dims, "{file}");
    }
    // The many-world recipes train the headline designs: the same features, filter and
    // exploration, only the worlds, batches and updates differ.
    for (recipe, design) in [("rooms-hrl-fast.toml", "rooms-hrl.toml"), ("rooms-hrl-gpu.toml", "rooms-hrl.toml"), ("mazes-hrl-fast.toml", "mazes-hrl.toml")] {
        let [r, d] = [recipe, design].map(|f| RunConfig::load(&configs.join(f)).unwrap_or_err(&configs.join(f)));
        let describe = |c: &RunConfig| c.run.hrl.layouts(0, 0, 0).map(|l| l.describe("L"));
        assert_eq!(describe(&r), describe(&d), "{recipe} vs {design}: features");
        assert_eq!(r.run.hrl.shield_margin, d.run.hrl.shield_margin, "{recipe} vs {design}: filter");
        for (a, b) in [(&r.run.hrl.l1, &d.run.hrl.l1), (&r.run.hrl.l2, &d.run.hrl.l2), (&r.run.hrl.l3.learner, &d.run.hrl.l3.learner)] {
            assert_eq!(
                (a.exploration_noise, a.random_action_probability, &a.hidden),
                (b.exploration_noise, b.random_action_probability, &b.hidden),
                "{recipe}"
            );
        }
        assert_eq!((r.sim.world.kind, &r.run.schedule), (d.sim.world.kind, &d.run.schedule), "{recipe}: world and curriculum");
    }
    let flat = [
        ("rooms-flat.toml", 4),
        ("mazes-flat.toml", 4),
        ("rooms-flat-lidar.toml", 4 + 16),
        ("mazes-flat-lidar.toml", 4 + 16),
        ("rooms-flat-lidar-fast.toml", 4 + 16),
        ("mazes-flat-lidar-fast.toml", 4 + 16),
        ("rooms-flat-paper.toml", 4),
        ("mazes-flat-paper.toml", 4),
        ("rooms-flat-sb3-recipe.toml", 4),
        ("rooms-flat-paper-searched.toml", 4),
    ];
    for (file, dim) in flat {
        let cfg = RunConfig::load(&configs.join(file)).unwrap_or_err(&configs.join(file));
        assert_eq!(cfg.run.agent, AgentKind::Flat, "{file}");
        let layout = flat_layout(0, cfg.run.flat.lidar_sectors, cfg.run.flat.lidar_range);
        layout.validate_sensor(beams(&cfg)).unwrap();
        assert_eq!(layout.dim(), dim, "{file}");
    }
    // The paper's design (every config named `*-paper*`: a cell's recipe or a candidate for it)
    // adds nothing, a collision ends its training episodes, and it trains on the embedded
    // defaults' (calibrated) worlds.
    for file in hrl.iter().map(|h| h.0).chain(flat.iter().map(|f| f.0)).filter(|f| f.contains("-paper")) {
        let cfg = RunConfig::load(&configs.join(file)).unwrap_or_err(&configs.join(file));
        assert_eq!(hrlnav::report::beyond_paper(&cfg.run, None), "", "{file}");
        assert!(cfg.run.train.collisions_end_episodes, "{file}");
        let defaults = hrlnav::config::Config::default().world;
        let kind = cfg.sim.world.kind;
        assert_eq!(cfg.sim.world.min_start_distance(kind), defaults.min_start_distance(kind), "{file}: the calibrated worlds");
    }
    // Every agent config in configs/ is one of those.
    let mut agents: Vec<String> = std::fs::read_dir(&configs)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains("-hrl") || n.contains("-flat"))
        .collect();
    agents.sort();
    let mut known: Vec<String> = hrl.iter().map(|h| h.0).chain(flat.iter().map(|f| f.0)).map(String::from).collect();
    known.sort();
    assert_eq!(agents, known);
}

/// L3's settings in the flat spelling of runs from before their grouping (`hrl.l3_*`, the
/// learner's fields directly under `[hrl.l3]`) read as the grouped spelling, and a wrong field
/// of either is named with its place.
#[test]
fn l3s_flat_spelling_reads_as_its_grouped_one() {
    let flat = "agent = \"hrl\"\n[hrl]\nl3_trail = 4\nl3_frontier = true\nl3_target_sectors = 8\nl3_recurrent = 3\n[hrl.l3]\nhidden = [16]\ngamma = 0.98\n";
    let grouped = "agent = \"hrl\"\n[hrl.l3]\nrecurrent = 3\n[hrl.l3.observation]\ntrail = 4\nfrontier = true\ntarget_sectors = 8\n\
                   [hrl.l3.learner]\nhidden = [16]\ngamma = 0.98\n";
    let (a, b) = (RunConfig::from_toml_str(flat, "flat").unwrap(), RunConfig::from_toml_str(grouped, "grouped").unwrap());
    assert_eq!(a.run.hrl, b.run.hrl);
    let top = &a.run.hrl.l3;
    assert_eq!((top.observation.trail, top.observation.frontier, top.recurrent, top.learner.hidden.clone()), (4, true, 3, vec![16]));
    // What a run writes is the grouped spelling, and reads back the same.
    let saved = a.to_toml().unwrap();
    assert!(saved.contains("[hrl.l3.observation]") && !saved.contains("l3_trail"), "{saved}");
    assert_eq!(RunConfig::from_toml_str(&saved, "saved").unwrap().run.hrl, a.run.hrl);
    // Where a file spells a field both ways, the grouped spelling wins.
    let both = RunConfig::from_toml_str("agent = \"hrl\"\n[hrl]\nl3_trail = 2\n[hrl.l3.observation]\ntrail = 4\n", "both").unwrap();
    assert_eq!(both.run.hrl.l3.observation.trail, 4);
    for (text, field) in [("[hrl]\nl3_trial = 4\n", "hrl.l3.observation"), ("[hrl.l3]\nhiden = [16]\n", "hrl.l3.learner")] {
        let err = RunConfig::from_toml_str(&format!("agent = \"hrl\"\n{text}"), "cfg.toml").unwrap_err().to_string();
        assert!(err.contains("cfg.toml") && err.contains(field), "{err}");
    }
}

/// A run's `config.toml` holds only what its agent reads: a hierarchy's no `[flat]`, no
/// `[collect]` and no `td3.hidden` (its layers set their own widths), a flat agent's no
/// `[hrl]`; and `[td3]`'s collection fields, as runs from before `[collect]` spell them, read
/// as `[collect]`.
#[test]
fn a_runs_config_holds_only_what_its_agent_reads() {
    let hrl = RunConfig::from_toml_str("agent = \"hrl\"\n", "hrl").unwrap().to_toml().unwrap();
    let table: toml::Table = hrl.parse().unwrap();
    assert!(!table.contains_key("flat") && !table.contains_key("collect") && table.contains_key("hrl"), "{hrl}");
    assert!(!table["td3"].as_table().unwrap().contains_key("hidden") && table["td3"].as_table().unwrap().contains_key("gamma"));
    let flat = RunConfig::from_toml_str("agent = \"flat\"\n", "flat").unwrap().to_toml().unwrap();
    let table: toml::Table = flat.parse().unwrap();
    assert!(!table.contains_key("hrl") && table.contains_key("collect") && table.contains_key("flat"), "{flat}");
    let old = RunConfig::from_toml_str("agent = \"flat\"\n[td3]\nhidden = [64]\nlearning_starts = 123\nexploration_noise = 0.3\n", "old").unwrap();
    assert_eq!((old.run.collect.learning_starts, old.run.collect.exploration_noise, old.run.td3.hidden.clone()), (123, 0.3, vec![64]));
    let err = RunConfig::from_toml_str("agent = \"flat\"\n[collect]\nbuffer_size = 0\n", "bad.toml").unwrap_err().to_string();
    assert!(err.contains("bad.toml") && err.contains("collect.buffer_size"), "{err}");
}

#[test]
fn a_config_with_a_base_is_its_base_with_the_fields_it_names() {
    let configs = root().join("configs");
    let load = |f: &str| RunConfig::load(&configs.join(f)).unwrap_or_err(&configs.join(f));
    let (base, probe) = (load("rooms-hrl-paper.toml"), load("rooms-hrl-paper-tol20.toml"));
    assert_eq!((base.run.hrl.subgoal_threshold, probe.run.hrl.subgoal_threshold), (0.15, 0.2));
    let mut back = probe.clone();
    back.run.hrl.subgoal_threshold = base.run.hrl.subgoal_threshold;
    assert_eq!(back.run, base.run, "only the named field differs");
    assert_eq!(toml::to_string(&back.sim).unwrap(), toml::to_string(&base.sim).unwrap());

    let dir = std::env::temp_dir().join(format!("hrlnav-config-base-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let missing = write("missing.toml", "base = \"nowhere.toml\"\n");
    let err = format!("{:#}", RunConfig::load(&missing).unwrap_err());
    assert!(err.contains("missing.toml: field `base` = \"nowhere.toml\"") && err.contains("cannot read config file"), "{err}");
    let looped = write("loop.toml", "base = \"loop.toml\"\n");
    let err = format!("{:#}", RunConfig::load(&looped).unwrap_err());
    assert!(err.contains("files deep (a loop?)"), "{err}");
    let typed = write("typed.toml", "base = 3\n");
    let err = format!("{:#}", RunConfig::load(&typed).unwrap_err());
    assert!(err.contains("typed.toml: field `base`: expected the path of a config file"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
