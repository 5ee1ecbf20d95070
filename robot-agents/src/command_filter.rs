//! Which commands an agent obeys: a pure function of the commands seen and the agent's clock,
//! so that the rules are tested without processes.
//!
//! Authentication is the transport's job (iceoryx2 shared memory that only the cell's user can
//! open; Zenoh TLS with mutual authentication and the coordinator's access control); this filter
//! rejects what an authenticated path can still deliver: a command for another robot or another
//! run of this agent, a command of a coordinator session other than the one the agent follows,
//! a replay of an earlier session's commands, and one out of sequence or repeated.
//!
//! Sessions: the agent follows the first coordinator session it hears. Another session is
//! adopted only when the followed one has sent nothing valid for [`TAKEOVER_S`] of the agent's
//! clock — by then the robot stands, its lease long expired — so a live coordinator cannot be
//! overridden, and a coordinator restarted after a crash (fault scenario S3) takes over. A
//! session once left is never followed again.

use weldcell_proto::wire::LeaseSample;

/// Silence of the followed coordinator session (s, agent clock) after which another session
/// may take over: ten default leases.
pub const TAKEOVER_S: f64 = 0.5;

/// Why a command was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// It failed its CRC, version or size checks.
    Malformed,
    /// It names another robot or another agent session.
    Addressee,
    /// It belongs to a coordinator session the agent does not follow (another live one, or
    /// one it left).
    Session,
    /// Its sequence number is not above the last one obeyed (a duplicate, reordered, or
    /// replayed command).
    Order,
}

/// Commands refused, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Refusals {
    /// CRC, version, size.
    pub malformed: u64,
    /// Another robot or agent session.
    pub addressee: u64,
    /// Another or an earlier coordinator session.
    pub session: u64,
    /// Out of sequence, duplicated or replayed.
    pub order: u64,
}

impl Refusals {
    /// All refusals.
    pub fn total(&self) -> u64 {
        self.malformed + self.addressee + self.session + self.order
    }
}

/// The command filter of one agent.
#[derive(Clone, Debug)]
pub struct CommandFilter {
    robot: u32,
    agent_session: u64,
    followed: Option<u64>,
    left: Vec<u64>,
    last_seq: u64,
    last_valid: f64,
    /// Refusals so far.
    pub refused: Refusals,
}

impl CommandFilter {
    /// The filter of robot index `robot` in agent session `agent_session`.
    pub fn new(robot: u32, agent_session: u64) -> CommandFilter {
        CommandFilter {
            robot,
            agent_session,
            followed: None,
            left: Vec::new(),
            last_seq: 0,
            last_valid: f64::NEG_INFINITY,
            refused: Refusals::default(),
        }
    }

    /// The coordinator session followed.
    pub fn followed(&self) -> Option<u64> {
        self.followed
    }

    /// The sequence number of the last command obeyed.
    pub fn last_seq(&self) -> u64 {
        self.last_seq
    }

    /// Counts a sample that failed decoding.
    pub fn malformed(&mut self) {
        self.refused.malformed += 1;
    }

    /// Whether to obey `l`, received at `now` (s, agent clock); refusals are counted.
    pub fn admit(&mut self, l: &LeaseSample, now: f64) -> Result<(), Refusal> {
        let r = self.check(l, now);
        match r {
            Err(Refusal::Malformed) => self.refused.malformed += 1,
            Err(Refusal::Addressee) => self.refused.addressee += 1,
            Err(Refusal::Session) => self.refused.session += 1,
            Err(Refusal::Order) => self.refused.order += 1,
            Ok(()) => {
                self.last_seq = l.seq;
                self.last_valid = now;
            }
        }
        r
    }

    fn check(&mut self, l: &LeaseSample, now: f64) -> Result<(), Refusal> {
        if l.robot != self.robot || l.agent_session != self.agent_session {
            return Err(Refusal::Addressee);
        }
        match self.followed {
            None => self.followed = Some(l.session),
            Some(s) if s == l.session => {}
            Some(s) => {
                if self.left.contains(&l.session) || now - self.last_valid < TAKEOVER_S {
                    return Err(Refusal::Session);
                }
                // The followed session fell silent: a new coordinator takes over.
                self.left.push(s);
                self.followed = Some(l.session);
                self.last_seq = 0;
            }
        }
        if l.seq <= self.last_seq {
            return Err(Refusal::Order);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lease(session: u64, seq: u64) -> LeaseSample {
        LeaseSample { robot: 1, session, seq, agent_session: 7, ..Default::default() }
    }

    #[test]
    fn follows_the_first_session_and_refuses_another_while_it_lives() {
        let mut g = CommandFilter::new(1, 7);
        assert_eq!(g.admit(&lease(100, 1), 0.0), Ok(()));
        assert_eq!(g.admit(&lease(666, 1), 0.01), Err(Refusal::Session));
        assert_eq!(g.admit(&lease(666, 2), TAKEOVER_S * 0.9), Err(Refusal::Session));
        assert_eq!(g.admit(&lease(100, 2), 0.02), Ok(()));
        assert_eq!(g.followed(), Some(100));
        assert_eq!(g.refused.session, 2);
    }

    #[test]
    fn refuses_duplicates_reordering_and_wrong_addressees() {
        let mut g = CommandFilter::new(1, 7);
        assert_eq!(g.admit(&lease(100, 5), 0.0), Ok(()));
        assert_eq!(g.admit(&lease(100, 5), 0.0), Err(Refusal::Order));
        assert_eq!(g.admit(&lease(100, 3), 0.0), Err(Refusal::Order));
        let mut other = lease(100, 9);
        other.robot = 0;
        assert_eq!(g.admit(&other, 0.0), Err(Refusal::Addressee));
        let mut old_run = lease(100, 9);
        old_run.agent_session = 6;
        assert_eq!(g.admit(&old_run, 0.0), Err(Refusal::Addressee));
        assert_eq!(g.last_seq(), 5);
        assert_eq!(g.refused, Refusals { malformed: 0, addressee: 2, session: 0, order: 2 });
    }

    #[test]
    fn a_restarted_coordinator_takes_over_after_silence_and_the_old_session_never_returns() {
        let mut g = CommandFilter::new(1, 7);
        assert_eq!(g.admit(&lease(100, 40), 1.0), Ok(()));
        // The coordinator dies; a new one starts after the takeover window.
        let t = 1.0 + TAKEOVER_S + 0.01;
        assert_eq!(g.admit(&lease(200, 1), t), Ok(()));
        assert_eq!(g.followed(), Some(200));
        // A replay of the old session, even with higher sequence numbers, even after the new
        // one falls silent.
        assert_eq!(g.admit(&lease(100, 41), t + 0.01), Err(Refusal::Session));
        assert_eq!(g.admit(&lease(100, 99), t + 10.0), Err(Refusal::Session));
        assert_eq!(g.refused.session, 2);
    }
}
