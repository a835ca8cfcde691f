//! One question asked of a study, immutable: the study's robot, task, trajectories, compensator
//! and settings, with the gains and H0 values under judgement and the input files they came
//! from. `certify` asks the study's own question; `check` swaps in a proposed gain file,
//! `optimize` synthesised gains, `--h0` other compensator gains. Each builds a new scenario
//! instead of changing the study, so the certificate always records what it judged.

use super::{H0Values, Study};
use crate::analysis::{CertifySettings, SensitivityProblem};
use crate::input::{InputError, InputLog};
use crate::kinematics::TaskSpace;
use crate::model::{Chain, Compensator, Gains};
use std::path::Path;

/// A study with the gains and H0 values a command judges.
#[derive(Debug, Clone)]
pub struct Scenario<'s> {
    study: &'s Study,
    gains: Gains,
    h0: H0Values,
    inputs: InputLog,
}

impl<'s> Scenario<'s> {
    /// The study's own question: its gains and H0 values.
    pub fn new(study: &'s Study) -> Self {
        Self {
            study,
            gains: study.gains.clone(),
            h0: study.h0.clone(),
            inputs: study.inputs.clone(),
        }
    }

    /// The same question for other gains, read from `file` (its contents `bytes`): the input
    /// record of the study's gains file is replaced by that of `file`, so the certificate's
    /// hash covers the gains it analysed.
    pub fn with_gains_file(mut self, gains: Gains, file: &Path, bytes: &[u8]) -> Self {
        let study_gains = self.study.gains_path.display().to_string();
        self.inputs.files.retain(|f| f.path != study_gains);
        self.inputs.record(file, bytes);
        self.gains = gains;
        self
    }

    /// The same question for gains computed rather than read (`optimize`): the inputs stay
    /// those the computation started from.
    pub fn with_gains(mut self, gains: Gains) -> Self {
        self.gains = gains;
        self
    }

    /// The same question for other H0 values.
    pub fn with_h0(mut self, h0: H0Values) -> Self {
        self.h0 = h0;
        self
    }

    /// The same question for the H0 values of a command line (`--h0 H…`: the first is the
    /// proposed one, the rest are compared); an empty list keeps the values.
    pub fn with_h0_list(self, h0_m_per_n: &[f64]) -> Result<Self, InputError> {
        Ok(match H0Values::from_list(h0_m_per_n)? {
            Some(h0) => self.with_h0(h0),
            None => self,
        })
    }

    /// The same question with another proposed H0 (the compared values kept).
    pub fn with_proposed_h0(mut self, h0_m_per_n: f64) -> Self {
        self.h0.proposed_m_per_n = h0_m_per_n;
        self
    }

    /// The study asked.
    pub fn study(&self) -> &'s Study {
        self.study
    }

    /// The robot.
    pub fn chain(&self) -> &'s Chain {
        &self.study.chain
    }

    /// The gains under judgement.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The H0 values under judgement.
    pub fn h0(&self) -> &H0Values {
        &self.h0
    }

    /// The task space.
    pub fn task(&self) -> TaskSpace {
        self.study.task
    }

    /// The compensator's filter and directions.
    pub fn compensator(&self) -> &'s Compensator {
        &self.study.compensator
    }

    /// The certificate's refinement settings.
    pub fn settings(&self) -> &'s CertifySettings {
        &self.study.settings
    }

    /// Every input file, with its SHA-256.
    pub fn inputs(&self) -> &InputLog {
        &self.inputs
    }

    /// The sensitivity problem (task, compliances Kp⁻¹, compensator directions).
    pub fn problem(&self) -> SensitivityProblem {
        SensitivityProblem {
            task: self.study.task,
            compliance: self.gains.compliance(),
            directions: self.study.compensator.directions_task.clone(),
        }
    }
}
