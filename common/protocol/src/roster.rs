//! Who a plant step is waiting for: the membership bookkeeping shared by the real plant
//! ([`crate::PlantRole`]) and the floor's ([`crate::NullPlant`]), so both take controls, deaths
//! and rejoins alike.

use crate::msg::ControlsMsg;
use crate::plant::Stale;

/// Per UAV of a plant (index `i` is UAV `i + 1`): whether its agent is alive, whether its
/// control of the current step is in, and whether that control said nothing fired; and the
/// agents found dead during the step.
#[derive(Clone, Debug)]
pub struct StepRoster {
    alive: Vec<bool>,
    /// Its control of this step is in (or its agent is dead).
    got: Vec<bool>,
    /// How many of `got` are set.
    have: usize,
    /// Its control said that nothing fired (the quiet set of the next states).
    quiet: Vec<bool>,
    /// Agents found dead while this step waited for them, in the order found.
    dead_now: Vec<u32>,
}

impl StepRoster {
    /// `agents` UAVs, all alive; call [`Self::begin_step`] before the first step.
    pub fn new(agents: usize) -> Self {
        Self {
            alive: vec![true; agents],
            got: vec![false; agents],
            have: 0,
            quiet: vec![false; agents],
            dead_now: Vec::new(),
        }
    }

    /// A new step: the control of every live agent is awaited, nobody is quiet or newly dead.
    pub fn begin_step(&mut self) {
        for (g, a) in self.got.iter_mut().zip(&self.alive) {
            *g = !a;
        }
        self.have = self.alive.iter().filter(|a| !**a).count();
        self.quiet.fill(false);
        self.dead_now.clear();
    }

    /// Per UAV: its agent is alive.
    pub fn alive(&self) -> &[bool] {
        &self.alive
    }

    /// Per UAV: its control of this step said that nothing fired.
    pub fn quiet(&self) -> &[bool] {
        &self.quiet
    }

    /// The agents found dead during this step (1-based ids).
    pub fn dead_now(&self) -> &[u32] {
        &self.dead_now
    }

    /// Takes control `m` for step `k`: the index of its UAV, or [`Stale`] if it is of another
    /// step, from no UAV of this plant, or the second from its sender.
    pub fn take(&mut self, k: u64, m: &ControlsMsg) -> Result<usize, Stale> {
        let i = (m.header.sender as usize)
            .checked_sub(1)
            .filter(|&i| i < self.got.len())
            .ok_or(Stale)?;
        if m.header.step != k || self.got[i] {
            return Err(Stale);
        }
        self.got[i] = true;
        self.have += 1;
        self.quiet[i] = m.telemetry.fired_mask == 0 && m.violation.is_none();
        Ok(i)
    }

    /// Whether every UAV has its control of this step.
    pub fn complete(&self) -> bool {
        self.have == self.alive.len()
    }

    /// The agents whose control of this step is still missing (1-based ids).
    pub fn missing(&self) -> impl Iterator<Item = u32> + '_ {
        self.got
            .iter()
            .enumerate()
            .filter(|(_, g)| !**g)
            .map(|(i, _)| i as u32 + 1)
    }

    /// Agent `id` is dead (if it was alive and its control is still missing): nothing more is
    /// awaited from it, and it joins this step's dead.
    pub fn confirm_dead(&mut self, id: u32) {
        let i = id as usize - 1;
        if self.alive[i] && !self.got[i] {
            self.alive[i] = false;
            self.got[i] = true;
            self.have += 1;
            self.dead_now.push(id);
        }
    }

    /// Agent `id` took its UAV back at this step: its control is awaited from now on. Returns
    /// false if it was alive already (nothing changes).
    pub fn rejoin(&mut self, id: u32) -> bool {
        let i = id as usize - 1;
        if self.alive[i] {
            return false;
        }
        self.alive[i] = true;
        self.got[i] = false;
        self.have -= 1;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;

    fn control(sender: u32, step: u64, fired_mask: u8) -> ControlsMsg {
        let mut m = ControlsMsg {
            header: Header { run: 1, step, sender },
            controls: Default::default(),
            telemetry: Default::default(),
            violation: None,
        };
        m.telemetry.fired_mask = fired_mask;
        m
    }

    #[test]
    fn a_step_waits_for_each_live_agent_once() {
        let mut r = StepRoster::new(3);
        r.begin_step();
        assert_eq!(r.take(0, &control(2, 0, 0)), Ok(1));
        assert_eq!(r.take(0, &control(2, 0, 0)), Err(Stale), "a second control");
        assert_eq!(r.take(0, &control(1, 1, 0)), Err(Stale), "another step");
        assert_eq!(r.take(0, &control(0, 0, 0)), Err(Stale), "no UAV 0");
        assert_eq!(r.take(0, &control(4, 0, 0)), Err(Stale), "no UAV 4");
        assert_eq!(r.take(0, &control(1, 0, 0b10)), Ok(0));
        assert_eq!(r.quiet(), [false, true, false], "UAV 2 fired nothing");
        assert_eq!(r.missing().collect::<Vec<_>>(), [3]);
        assert!(!r.complete());
        r.confirm_dead(3);
        r.confirm_dead(1);
        assert!(r.complete());
        assert_eq!(
            (r.alive(), r.dead_now()),
            (&[true, true, false][..], &[3][..]),
            "1 had sent"
        );

        // The next step does not wait for the dead, until it rejoins.
        r.begin_step();
        assert_eq!((r.complete(), r.dead_now().len()), (false, 0));
        assert_eq!(r.missing().collect::<Vec<_>>(), [1, 2]);
        assert!(r.rejoin(3));
        assert!(!r.rejoin(3), "alive already");
        assert_eq!(r.missing().collect::<Vec<_>>(), [1, 2, 3]);
        for id in 1..=3 {
            assert_eq!(r.take(1, &control(id, 1, 1)), Ok(id as usize - 1));
        }
        assert!(r.complete());
        assert_eq!(r.quiet(), [false; 3]);
    }
}
