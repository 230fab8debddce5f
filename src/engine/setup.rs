//! From a run's parameters to what the simulation needs: the one place where a
//! [`Campaign`] meets [`crate::sim`], so that neither imports the other.

use crate::campaign::{Campaign, ParamError, Params, RunSpec};
use crate::sim::{NoiseSetup, PairSetup, SideSetup};

/// Turns a campaign's runs into [`PairSetup`]s (`use dfsim::engine::CampaignSetup` to
/// call `campaign.setup(&run)`).
pub trait CampaignSetup {
    /// Everything the paired simulation of `run` needs, or why this combination is invalid.
    fn setup(&self, run: &RunSpec) -> Result<PairSetup, ParamError>;

    /// Like [`CampaignSetup::setup`], for parameters built or edited by the caller.
    fn setup_params(&self, p: &Params) -> Result<PairSetup, ParamError>;
}

impl CampaignSetup for Campaign {
    fn setup(&self, run: &RunSpec) -> Result<PairSetup, ParamError> {
        self.setup_params(&self.params(run))
    }

    fn setup_params(&self, p: &Params) -> Result<PairSetup, ParamError> {
        let (prototype, model, factors) = p.scenarios()?;
        // Before anything is allocated for the run: a combination of axis values can
        // exceed a cap that each value alone, checked at load, does not.
        self.check_limits(&prototype, &model)?;
        let testbed = p.testbed_setup(&prototype, &model, &factors)?;
        // The allocator of the other side is the declared one seen through the laws: the
        // torque row scales with λ_x (lever arms), the force rows not at all.
        let (ps, ms) = if self.thrusters_on_model() {
            (1.0 / factors.length(), 1.0)
        } else {
            (1.0, factors.length())
        };
        let proto_alloc = self.scaled_allocator(ps, prototype.max_thrust_n);
        let model_alloc = self.scaled_allocator(ms, model.max_thrust_n);
        Ok(PairSetup {
            prototype: SideSetup {
                scenario: prototype,
                allocator: proto_alloc,
            },
            model: SideSetup {
                scenario: model,
                allocator: model_alloc,
            },
            factors,
            divergence_bound: p.divergence_bound,
            time_limit: self.run_time_limit,
            recording: self.recording,
            testbed,
            noise: self.noise.as_ref().map(|config| NoiseSetup {
                config: config.clone(),
                campaign_seed: self.seed,
                noise_seed: p.noise_seed,
                pairing: p.noise_pairing,
            }),
        })
    }
}
