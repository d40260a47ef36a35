//! HAC's transitions: the per-layer reward `r_{t,i}` is §3's, and each kind a layer stores
//! (issued, hindsight action, collision copy, test penalty, hindsight goals) holds exactly
//! the observations, action, reward and terminal flag computed here by hand.

use glam::Vec2;
use hrlnav::agent::hrl::Layer;
use hrlnav::config::Config;
use hrlnav::sim::motion::Motion;
use hrlnav::sim::robot::RobotParams;
use hrlnav::train::hac::{
    GoalRule, Hindsight, SpanEnd, SpanStep, Transition, hindsight_goal_action, hindsight_goals, hindsight_subgoal_action, r_speed, reward, span_transitions,
};

const PENALTY: f32 = -1.0;

/// A span whose obs, next, issued and achieved actions are told apart by their values.
fn span<'a>(issued: &'a [f32], achieved: &'a [f32]) -> SpanEnd<'a> {
    SpanEnd {
        obs: &[1.0, 2.0],
        next: &[3.0, 4.0],
        issued,
        achieved,
        reward: 0.25,
        done: false,
        terminated: false,
        collided: false,
        tested: false,
        reached: false,
    }
}

fn stored(action: &[f32], reward: f32, terminal: bool) -> Transition {
    Transition { obs: vec![1.0, 2.0], action: action.to_vec(), reward, next: vec![3.0, 4.0], terminal }
}

#[test]
fn the_layer_reward_is_r_prog_for_l1_and_adds_r_env_above() {
    assert_eq!(reward(Layer::L1, 10.0, 0.5), 0.5, "L1 learns from its progress alone");
    assert_eq!(reward(Layer::L2, 10.0, 0.5), 10.5, "L2: r_env + r_prog");
    assert_eq!(reward(Layer::L3, -2.0, 0.25), -1.75, "L3: r_env + r_act");
}

#[test]
fn a_span_stores_the_issued_action_without_hindsight() {
    let (issued, achieved) = ([0.5, -0.5], [0.1, 0.2]);
    assert_eq!(span_transitions(&span(&issued, &achieved), Hindsight::Off, PENALTY), vec![stored(&issued, 0.25, false)]);
}

#[test]
fn beside_hindsight_the_issued_action_is_stored_on_every_span() {
    // The paper's "additional interactions": the hindsight action, then the issued one, each
    // ending as the span did.
    let (issued, achieved) = ([0.5, -0.5], [0.1, 0.2]);
    assert_eq!(span_transitions(&span(&issued, &achieved), Hindsight::Beside, PENALTY), vec![stored(&achieved, 0.25, false), stored(&issued, 0.25, false)]);
    let done = SpanEnd { done: true, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&done, Hindsight::Beside, PENALTY), vec![stored(&achieved, 0.25, true), stored(&issued, 0.25, true)]);
    // A collision is stored once, as under HAC's reading; a missed test still costs its penalty.
    let through = SpanEnd { collided: true, done: true, reward: -10.0, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&through, Hindsight::Beside, PENALTY), span_transitions(&through, Hindsight::Replace, PENALTY));
    let missed = SpanEnd { tested: true, ..span(&issued, &achieved) };
    assert_eq!(
        span_transitions(&missed, Hindsight::Beside, PENALTY),
        vec![stored(&achieved, 0.25, false), stored(&issued, 0.25, false), stored(&issued, PENALTY, true)]
    );
}

#[test]
fn l1s_speed_term_costs_the_gap_to_l2s_velocity() {
    let robot = RobotParams::from_config(&Config::default());
    let span = robot.v_max - robot.v_min;
    assert_eq!(r_speed(0.3, 0.3, 0.5, &robot), 0.0);
    assert!((r_speed(robot.v_max, robot.v_min, 0.5, &robot) + 0.5).abs() < 1e-6);
    assert!((r_speed(0.2, 0.3, 1.0, &robot) + 0.1 / span).abs() < 1e-6);
    assert_eq!(r_speed(0.0, robot.v_max, 0.0, &robot), 0.0);
}

#[test]
fn a_span_stores_what_the_layer_below_achieved_with_hindsight() {
    let (issued, achieved) = ([0.5, -0.5], [0.1, 0.2]);
    assert_eq!(span_transitions(&span(&issued, &achieved), Hindsight::Replace, PENALTY), vec![stored(&achieved, 0.25, false)]);
}

#[test]
fn the_layers_own_end_and_the_episodes_are_terminal() {
    let (issued, achieved) = ([0.5, -0.5], [0.1, 0.2]);
    let done = SpanEnd { done: true, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&done, Hindsight::Replace, PENALTY), vec![stored(&achieved, 0.25, true)]);
    let terminated = SpanEnd { terminated: true, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&terminated, Hindsight::Replace, PENALTY), vec![stored(&achieved, 0.25, true)]);
}

#[test]
fn a_collision_also_stores_the_issued_action_with_the_collision() {
    let (issued, achieved) = ([0.5, -0.5], [0.1, 0.2]);
    // Collisions ending episodes: both copies terminal.
    let ended = SpanEnd { collided: true, terminated: true, reward: -10.0, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&ended, Hindsight::Replace, PENALTY), vec![stored(&achieved, -10.0, true), stored(&issued, -10.0, true)]);
    // Training through collisions: the copy carries the reward, not the layer's own end.
    let through = SpanEnd { collided: true, done: true, reward: -10.0, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&through, Hindsight::Replace, PENALTY), vec![stored(&achieved, -10.0, true), stored(&issued, -10.0, false)]);
    // Without hindsight the issued action is stored once.
    assert_eq!(span_transitions(&ended, Hindsight::Off, PENALTY), vec![stored(&issued, -10.0, true)]);
}

#[test]
fn a_missed_test_costs_the_penalty_terminal_and_a_reached_one_nothing() {
    let (issued, achieved) = ([0.5, -0.5], [0.1, 0.2]);
    let missed = SpanEnd { tested: true, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&missed, Hindsight::Replace, PENALTY), vec![stored(&achieved, 0.25, false), stored(&issued, PENALTY, true)]);
    let reached = SpanEnd { tested: true, reached: true, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&reached, Hindsight::Replace, PENALTY).len(), 1);
    // An episode that terminated under the test is judged by its own transition.
    let terminated = SpanEnd { tested: true, terminated: true, ..span(&issued, &achieved) };
    assert_eq!(span_transitions(&terminated, Hindsight::Replace, PENALTY), vec![stored(&achieved, 0.25, true)]);
}

#[test]
fn hindsight_actions_are_what_was_achieved_normalised() {
    let robot = RobotParams::from_config(&Config::default());
    assert_eq!(hindsight_goal_action(Vec2::new(0.5, -2.0), 1.0), [0.5, -1.0], "clipped to the action box");
    // 0.15 m in 3 steps of 0.2 s is 0.25 m/s, the middle of [0, 0.5].
    assert_eq!((robot.dt, robot.v_min, robot.v_max), (0.2, 0.0, 0.5), "the defaults this case is computed for");
    let achieved = Motion { translation: Vec2::new(0.15, 0.0), rotation: 0.3 };
    let h = hindsight_subgoal_action(achieved, 3, 0.3, &robot);
    assert!((h[0] - 0.5).abs() < 1e-6 && h[1].abs() < 1e-6 && h[2].abs() < 1e-5, "{h:?}");
}

/// Two steps straight ahead, 0.1 m each, from where the (sub)goal was issued.
fn two_steps(r_env: [f32; 2], terminated: bool) -> Vec<SpanStep> {
    let at = |x: f32| Motion { translation: Vec2::new(x, 0.0), rotation: 0.0 };
    (0..2)
        .map(|k| SpanStep {
            before: at(0.1 * k as f32),
            after: at(0.1 * (k + 1) as f32),
            action: vec![k as f32],
            r_env: r_env[k],
            r_speed: 0.0,
            terminated: terminated && k == 1,
            sensing_before: vec![10.0 + k as f32],
            sensing_after: vec![11.0 + k as f32],
        })
        .collect()
}

#[test]
fn hindsight_goals_relabel_the_span_with_where_the_robot_ended() {
    let rule = GoalRule { threshold: 0.05, bonus: 1.0 };
    // The robot ended 0.2 m ahead: that is the relabelled goal. Progress seen as the distance left.
    let obs = |m: Motion| vec![0.2 - m.translation.x];
    let got = hindsight_goals(Layer::L2, &two_steps([0.5, -0.25], false), Vec2::new(0.2, 0.0), rule, true, true, obs);
    assert_eq!(got.len(), 2);
    let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
    // Step 1: 0.2 → 0.1 m left of 0.2: r_prog 0.5, plus r_env 0.5; not yet reached.
    assert_eq!((got[0].obs[0], got[0].next[0], got[0].action.clone(), got[0].terminal), (10.0, 11.0, vec![0.0], false));
    assert!(close(got[0].obs[1], 0.2) && close(got[0].next[1], 0.1) && close(got[0].reward, 1.0), "{:?}", got[0]);
    // Step 2: 0.1 → 0 m: r_prog 0.5 + bonus 1, plus r_env −0.25; reached, terminal.
    assert!(close(got[1].reward, 1.25) && got[1].terminal, "{:?}", got[1]);
    // L1's reward has no r_env.
    let l1 = hindsight_goals(Layer::L1, &two_steps([0.5, -0.25], false), Vec2::new(0.2, 0.0), rule, true, true, obs);
    assert!(close(l1[0].reward, 0.5) && close(l1[1].reward, 1.5), "{l1:?}");
    // L1's speed term is kept as it was: the relabelled subgoal keeps its velocity.
    let slow: Vec<SpanStep> = two_steps([0.5, -0.25], false).into_iter().map(|s| SpanStep { r_speed: -0.1, ..s }).collect();
    let l1 = hindsight_goals(Layer::L1, &slow, Vec2::new(0.2, 0.0), rule, true, true, obs);
    assert!(close(l1[0].reward, 0.4) && close(l1[1].reward, 1.4), "{l1:?}");
}

#[test]
fn hindsight_goals_keep_the_episodes_termination() {
    let rule = GoalRule { threshold: 0.05, bonus: 1.0 };
    // Relabelled 0.3 m ahead, the robot stopped at 0.2 m: not reached, but the episode ended.
    let got = hindsight_goals(Layer::L1, &two_steps([0.0, 0.0], true), Vec2::new(0.3, 0.0), rule, true, true, |_| Vec::new());
    assert_eq!(got.iter().map(|t| t.terminal).collect::<Vec<_>>(), vec![false, true]);
}

#[test]
fn no_hindsight_goals_where_reached_switched_off_or_not_moved() {
    let rule = GoalRule { threshold: 0.05, bonus: 1.0 };
    let steps = two_steps([0.0, 0.0], false);
    let goals = |achieved: Vec2, hindsight: bool, missed: bool| hindsight_goals(Layer::L1, &steps, achieved, rule, hindsight, missed, |_| Vec::new()).len();
    assert_eq!(goals(Vec2::new(0.2, 0.0), true, true), 2);
    assert_eq!(goals(Vec2::new(0.2, 0.0), true, false), 0, "a reached (sub)goal needs no relabelling");
    assert_eq!(goals(Vec2::new(0.2, 0.0), false, true), 0, "the layer stopped collecting hindsight");
    assert_eq!(goals(Vec2::new(0.04, 0.0), true, true), 0, "ended within reach of the start: nothing to learn");
}
