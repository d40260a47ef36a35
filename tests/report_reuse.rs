//! `hrlnav report --reuse-evaluations`: an evaluation is kept under the digest of what it
//! deploys and the trials asked, and taken again only while both are the same.

use hrlnav::report::reuse::{EvalKey, read_trials_csv};
use hrlnav::report::{ReportRequest, run};

#[test]
fn the_per_trial_csv_reads_back_as_the_trials() {
    let csv = "trial,success,collision,timeout,steps,path_length,shortest_path,spl,stop_success\n\
               0,1,0,0,272,23.465,3.456,0.1473,1\n1,0,1,0,9,0.812,,0.0000,\n\n";
    let eps = read_trials_csv(csv).unwrap();
    assert_eq!(eps.len(), 2);
    assert!(eps[0].success && !eps[0].collision && eps[0].steps == 272 && eps[0].path_length == 23.465 && eps[0].shortest_path == Some(3.456));
    assert!(!eps[1].success && eps[1].collision && eps[1].shortest_path.is_none());
    let err = format!("{:#}", read_trials_csv("trial,success,collision,timeout,steps,path_length,shortest_path\n0,1,0,0,x,1,2\n").unwrap_err());
    assert!(err.contains("row 0: steps is no number"), "{err}");
    let err = format!("{:#}", read_trials_csv("trial,success\n0,1\n").unwrap_err());
    assert!(err.contains("no column collision"), "{err}");
}

#[test]
fn the_key_follows_every_deployed_file_but_not_the_checkpoint() {
    let dir = std::env::temp_dir().join(format!("hrlnav-reuse-key-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.toml"), "agent = \"flat\"\n").unwrap();
    std::fs::write(dir.join("policy.bpk"), [1u8, 2, 3]).unwrap();
    let key = || EvalKey::new(Some(&dir), "flat", "rooms", Some(10), None, None, "simulator").unwrap();
    let first = key();
    assert_eq!(first.files.keys().collect::<Vec<_>>(), ["config.toml", "policy.bpk"]);
    std::fs::write(dir.join("checkpoint.bpk"), [9u8]).unwrap();
    std::fs::write(dir.join("metrics.csv"), "step\n1\n").unwrap();
    assert_eq!(key(), first, "neither the checkpoint nor the training record is deployed");
    std::fs::write(dir.join("policy.bpk"), [1u8, 2, 4]).unwrap();
    assert_ne!(key(), first, "a changed policy is another evaluation");
    std::fs::write(dir.join("policy.bpk"), [1u8, 2, 3]).unwrap();
    std::fs::write(dir.join("p3.bpk"), [7u8]).unwrap();
    assert_ne!(key(), first, "a retrained p3 is another evaluation");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The success of the `agent` cell in rooms in `results/table.json`.
fn rooms_success(results: &std::path::Path, agent: &str) -> f64 {
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(results.join("table.json")).unwrap()).unwrap();
    let cell = json.as_array().unwrap().iter().find(|c| c["agent"] == agent && c["world"] == "rooms").unwrap();
    cell["seeds"][0]["summary"]["success"].as_f64().unwrap()
}

#[test]
fn a_kept_evaluation_is_taken_again_only_when_asked_and_while_its_key_holds() {
    // No run folders: the random walker and the explorer are the only cells, one trial each.
    let results = std::env::temp_dir().join(format!("hrlnav-reuse-report-{}", std::process::id()));
    std::fs::create_dir_all(&results).unwrap();
    let report = |reuse_evaluations: bool| {
        run(&ReportRequest { results: results.clone(), trials: Some(1), seed: None, out: results.join("table.md"), shield_margin: None, reuse_evaluations })
            .unwrap()
    };
    report(false);
    let kept_path = results.join("trials/random-rooms.json");
    let mut kept: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&kept_path).unwrap()).unwrap();
    let measured = rooms_success(&results, "random");
    assert_eq!(kept["summary"]["success"].as_f64().unwrap(), measured);
    // A mark no single trial can score shows which evaluation the table holds.
    kept["summary"]["success"] = serde_json::json!(0.25);
    std::fs::write(&kept_path, serde_json::to_string(&kept).unwrap()).unwrap();
    report(true);
    assert_eq!(rooms_success(&results, "random"), 0.25, "reused when asked and the key holds");
    kept["key"]["seed"] = serde_json::json!(5);
    std::fs::write(&kept_path, serde_json::to_string(&kept).unwrap()).unwrap();
    report(true);
    assert_eq!(rooms_success(&results, "random"), measured, "evaluated again when the key differs");
    kept["key"]["seed"] = serde_json::Value::Null;
    std::fs::write(&kept_path, serde_json::to_string(&kept).unwrap()).unwrap();
    report(false);
    assert_eq!(rooms_success(&results, "random"), measured, "evaluated again unless asked");
    std::fs::write(&kept_path, "{").unwrap();
    let err = format!(
        "{:#}",
        run(&ReportRequest {
            results: results.clone(),
            trials: Some(1),
            seed: None,
            out: results.join("table.md"),
            shield_margin: None,
            reuse_evaluations: true
        })
        .unwrap_err()
    );
    assert!(err.contains("random-rooms.json: not an evaluation the report kept"), "{err}");
    std::fs::remove_dir_all(&results).unwrap();
}
