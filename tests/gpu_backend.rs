//! GPU backend selection from the command line: `gpu` without an adapter is a clear error,
//! `auto` says what it picked, and the bench names the adapter it ran on.

mod common;

use std::process::{Command, Output};

use common::gpu_or_skip;

fn hrlnav(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hrlnav")).args(args).envs(env.iter().copied()).output().expect("binary runs")
}

/// Points the Vulkan loader at a driver list that does not exist: no adapter at all.
const NO_VULKAN: [(&str, &str); 2] = [("VK_ICD_FILENAMES", "/nonexistent/icd.json"), ("VK_DRIVER_FILES", "/nonexistent/icd.json")];

#[test]
fn gpu_backend_without_an_adapter_is_a_clear_error() {
    let out = hrlnav(&["bench", "--envs", "4", "--steps", "2", "--backend", "gpu", "--json"], &NO_VULKAN);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail: {stderr}");
    assert!(stderr.contains("no Vulkan adapter found") && stderr.contains("--backend cpu"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn gpu_auto_backend_falls_back_to_the_cpu_and_says_so() {
    let out = hrlnav(&["bench", "--envs", "4", "--steps", "2", "--backend", "auto", "--json"], &NO_VULKAN);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("backend auto: CPU"), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["backend"].as_str().unwrap().starts_with("cpu"), "{v}");
    assert!(v.get("adapter").is_none(), "{v}");
}

#[test]
fn gpu_bench_reports_the_adapter_with_and_without_host_copies() {
    let Some(ctx) = gpu_or_skip("gpu_bench_reports_the_adapter_with_and_without_host_copies") else { return };
    let name = ctx.report().name;
    for (extra, host) in [(None, true), (Some("--device-grids"), false)] {
        let mut args = vec!["bench", "--env", "mazes", "--envs", "8", "--steps", "3", "--backend", "gpu", "--json"];
        args.extend(extra);
        let out = hrlnav(&args, &[]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["adapter"]["name"].as_str(), Some(name.as_str()), "{v}");
        assert!(v["adapter"]["type"].is_string(), "{v}");
        assert_eq!(v["host_observations"].as_bool(), Some(host), "{v}");
        assert!(v["env_steps_per_sec"].as_f64().unwrap() > 0.0, "{v}");
        assert_eq!(v["readback_s"].as_f64().unwrap() > 0.0, host, "{v}");
    }
}

#[test]
fn gpu_device_grids_need_the_gpu_backend() {
    let out = hrlnav(&["bench", "--envs", "4", "--steps", "2", "--backend", "cpu", "--device-grids"], &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("need the GPU backend"), "{stderr}");
}
