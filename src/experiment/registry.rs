//! The paper's experiments: arms, budgets, and what the paper reports for each arm.
//!
//! Every arm is a list of `gpucur train` flags on top of the default recipe (the preset
//! `gpucur train` picks for the task: `explore-sil` on maze sparse and very sparse, else `fast`);
//! the flags the user passes after `--` go to every arm. Budgets are the paper's x-axes
//! (Fig. 5, 6, 9) or training lengths (Table 1) where the paper gives them; where it does not
//! (Fig. 8, the pre-training of Fig. 9) the budget is ours and says so in `about`.
//! The paper's figures are read from its plots (`shared/reference.md`, "Learning anchors").

/// What an arm's run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmKind {
    /// Trained with `gpucur train`, then evaluated on its final checkpoint.
    Train,
    /// Not trained: a uniformly random policy, evaluated with `gpucur eval --random` and the
    /// arm's flags (the paper's random-exploration baseline).
    Random,
    /// Not trained: the final checkpoint of another arm (same seed), evaluated "as is" with the
    /// arm's flags (Table 1's "run as is").
    EvalOf(&'static str),
}

/// The summary's score: which `gpucur eval` figure an experiment compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Score {
    /// `success_rate` (the maze with the goal reward).
    Success,
    /// `rooms_visited_mean` (coverage without reward).
    Rooms,
    /// `distance_mean` (the platformer).
    Distance,
}

impl Score {
    /// The `gpucur eval --json` field.
    pub fn eval_field(self) -> &'static str {
        match self {
            Score::Success => "success_rate",
            Score::Rooms => "rooms_visited_mean",
            Score::Distance => "distance_mean",
        }
    }

    /// The training metric drawn as the experiment's curves.
    pub fn metric(self) -> &'static str {
        match self {
            Score::Success => "charts/success_rate",
            Score::Rooms => "charts/rooms_visited",
            Score::Distance => "charts/distance",
        }
    }
}

/// One arm of an experiment.
#[derive(Debug, Clone)]
pub struct Arm {
    /// Its name: a directory name under `--out` and a legend entry.
    pub name: &'static str,
    /// Train or evaluate-only.
    pub kind: ArmKind,
    /// `gpucur train` flags (Train), `gpucur eval` env flags (Random, EvalOf).
    pub flags: &'static [&'static str],
    /// Start from the final checkpoint of this arm's run of the same seed (`--init`).
    pub init_from: Option<&'static str>,
    /// This arm's budget as a share of the experiment's steps (pre-training: its own).
    pub steps_share: f64,
    /// What the paper reports for this arm.
    pub paper: &'static str,
}

impl Arm {
    const fn train(name: &'static str, flags: &'static [&'static str], paper: &'static str) -> Arm {
        Arm {
            name,
            kind: ArmKind::Train,
            flags,
            init_from: None,
            steps_share: 1.0,
            paper,
        }
    }

    /// The arms this one needs finished first.
    pub fn needs(&self) -> Option<&'static str> {
        match self.kind {
            ArmKind::EvalOf(a) => Some(a),
            _ => self.init_from,
        }
    }
}

/// One experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// `gpucur experiment NAME`.
    pub name: &'static str,
    /// The paper's figure or table.
    pub figure: &'static str,
    /// What it shows, and where its budget comes from.
    pub about: &'static str,
    /// Flags every arm gets (train and eval alike), before the arm's own.
    pub common: &'static [&'static str],
    /// The arms, in dependency order (an arm's `init_from` / `EvalOf` comes earlier).
    pub arms: Vec<Arm>,
    /// Default budget in agent steps per trained arm (times its `steps_share`).
    pub steps: u64,
    /// What the summary compares.
    pub score: Score,
}

impl Experiment {
    /// The arm called `name`.
    pub fn arm(&self, name: &str) -> Option<&Arm> {
        self.arms.iter().find(|a| a.name == name)
    }
}

fn fig5(
    name: &'static str,
    task: &'static [&'static str],
    steps: u64,
    paper: [&'static str; 3],
) -> Experiment {
    Experiment {
        name,
        figure: "Fig. 5",
        about: "success rate vs agent steps for ICM, ICM-pixels and no curiosity; budget: the paper's x-axis",
        common: task,
        arms: vec![
            Arm::train("icm", &["--curiosity", "icm"], paper[0]),
            Arm::train("icm-pixels", &["--curiosity", "pixels"], paper[1]),
            Arm::train("none", &["--curiosity", "none"], paper[2]),
        ],
        steps,
        score: Score::Success,
    }
}

/// Every experiment, in the order `--list` shows them.
pub fn experiments() -> Vec<Experiment> {
    let mut v = vec![
        fig5(
            "fig5-dense",
            &["--task", "dense"],
            9_000_000,
            [
                "0.5 at 2.4M, 0.9 at 3.0M, >= 0.99 at 4.2M steps",
                "0.9 at 5.0M",
                "0.5 at 4.5M, plateau ~0.7",
            ],
        ),
        fig5(
            "fig5-sparse",
            &["--task", "sparse"],
            9_000_000,
            ["0.5 at 4.9M, 0.9 at 6.6M, 1.0 by 7.0M", "0.9 at 5.4M", "~0"],
        ),
        fig5(
            "fig5-very-sparse",
            &["--task", "very-sparse"],
            10_000_000,
            [
                "rises at 6.2-6.7M, plateau ~0.68 (2 of 3 seeds solve)",
                "~0",
                "~0",
            ],
        ),
    ];
    v.push(Experiment {
        name: "fig6-noise",
        figure: "Fig. 6",
        about: "sparse with a fixed 40% region of white noise; budget: the paper's x-axis",
        common: &["--task", "sparse", "--noise"],
        arms: vec![
            Arm::train("icm", &["--curiosity", "icm"], "0.9 at ~15.8M"),
            Arm::train("icm-pixels", &["--curiosity", "pixels"], "struggles"),
        ],
        steps: 20_000_000,
        score: Score::Success,
    });
    v.push(Experiment {
        name: "noise-sanity",
        figure: "Sec. 4.1",
        about: "random-noise rewards against ICM on sparse; budget: Fig. 5's",
        common: &["--task", "sparse"],
        arms: vec![
            Arm::train("icm", &["--curiosity", "icm"], "1.0 by 7.0M"),
            Arm::train(
                "noise-uniform",
                &["--curiosity", "noise-uniform"],
                "never reaches the goal",
            ),
            Arm::train(
                "noise-gaussian",
                &["--curiosity", "noise-gaussian"],
                "never reaches the goal",
            ),
            Arm::train(
                "noise-laplace",
                &["--curiosity", "noise-laplace"],
                "never reaches the goal",
            ),
        ],
        steps: 9_000_000,
        score: Score::Success,
    });
    v.push(Experiment {
        name: "fig8-coverage",
        figure: "Fig. 8",
        about: "rooms visited per 2100-tic episode without reward, from the sparse spawn: ICM \
                against the random policy; budget ours (the paper gives none)",
        common: &["--task", "sparse", "--no-reward"],
        arms: vec![
            Arm::train(
                "icm",
                &["--curiosity", "icm"],
                "many more rooms than random",
            ),
            Arm {
                name: "random",
                kind: ArmKind::Random,
                flags: &[],
                init_from: None,
                steps_share: 0.0,
                paper: "few rooms",
            },
        ],
        steps: 5_000_000,
        score: Score::Rooms,
    });
    v.push(Experiment {
        name: "fig9-transfer",
        figure: "Fig. 9",
        about: "curiosity-only pre-training on the pretrain map, then very sparse with the reward: \
                fine-tuned against from scratch; budget: 10M on very sparse, pre-training ours (5M)",
        common: &[],
        arms: vec![
            Arm {
                name: "pretrain",
                kind: ArmKind::Train,
                flags: &["--map", "pretrain", "--task", "dense", "--no-reward"],
                init_from: None,
                steps_share: 0.5,
                paper: "(pre-training, no reward)",
            },
            Arm {
                name: "fine-tuned",
                kind: ArmKind::Train,
                flags: &["--task", "very-sparse"],
                init_from: Some("pretrain"),
                steps_share: 1.0,
                paper: "faster and higher than scratch",
            },
            Arm::train("scratch", &["--task", "very-sparse"], "rises at 6.2-6.7M, plateau ~0.68"),
        ],
        steps: 10_000_000,
        score: Score::Success,
    });
    v.push(table1());
    v
}

fn table1() -> Experiment {
    let eval_of = |name, level, paper| Arm {
        name,
        kind: ArmKind::EvalOf("level1"),
        flags: level,
        init_from: None,
        steps_share: 0.0,
        paper,
    };
    let tuned = |name, level, paper| Arm {
        name,
        kind: ArmKind::Train,
        flags: level,
        init_from: Some("level1"),
        steps_share: 1.0,
        paper,
    };
    Experiment {
        name: "table1-mario",
        figure: "Table 1",
        about: "the platformer with curiosity only: level 1 from scratch, then levels 2 and 3 \
                run as is, fine-tuned and from scratch (distance, mean ± stderr); budget: 1.5M \
                as in the paper",
        common: &["--env", "platformer"],
        arms: vec![
            Arm::train("level1", &["--level", "1"], "711 ± 59"),
            eval_of("level2-as-is", &["--level", "2"], "31.9 ± 4.2"),
            tuned("level2-fine-tuned", &["--level", "2"], "466 ± 38"),
            Arm::train("level2-scratch", &["--level", "2"], "399.7 ± 22.5"),
            eval_of("level3-as-is", &["--level", "3"], "319.3 ± 9.7"),
            tuned("level3-fine-tuned", &["--level", "3"], "97.5 ± 17.4"),
            Arm::train("level3-scratch", &["--level", "3"], "11.8 ± 3.3"),
        ],
        steps: 1_500_000,
        score: Score::Distance,
    }
}

/// The experiment called `name`, or an error listing the names there are.
pub fn experiment(name: &str) -> crate::Result<Experiment> {
    let all = experiments();
    let names: Vec<&str> = all.iter().map(|e| e.name).collect();
    all.iter().find(|e| e.name == name).cloned().ok_or_else(|| {
        crate::Error::config(format!(
            "unknown experiment {name:?}; there are: {} (gpucur experiment --list)",
            names.join(", ")
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dependencies_come_first() {
        for e in experiments() {
            for (i, a) in e.arms.iter().enumerate() {
                if let Some(dep) = a.needs() {
                    let j = e.arms.iter().position(|b| b.name == dep);
                    assert!(
                        j.is_some_and(|j| j < i),
                        "{}: {} needs {dep}",
                        e.name,
                        a.name
                    );
                    assert_eq!(e.arm(dep).unwrap().kind, ArmKind::Train);
                }
            }
        }
    }
}
