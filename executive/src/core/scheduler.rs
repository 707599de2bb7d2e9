//! When a control period runs, as data on monotonic time (a UTC step must not run or skip one).
//!
//! A period runs when the frontseat's answer to the poll (its `$OSI`) arrives, so the command
//! acts on the freshest data, but never sooner than 3/4 of a period after the last (the gains
//! are per period: a faster poll must not speed the loop up); one runs anyway when no answer
//! came for 3/2 of a period. The shell sleeps until [`PeriodScheduler::poll_timeout`].

use std::time::Duration;

/// Why a period runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trigger {
    /// The frontseat answered the poll.
    Answer,
    /// No answer came in time.
    Fallback,
}

/// The period trigger rules.
#[derive(Debug, Clone)]
pub struct PeriodScheduler {
    period: Duration,
    last: Option<Duration>,
}

impl PeriodScheduler {
    pub fn new(period: Duration) -> Self {
        PeriodScheduler { period, last: None }
    }

    /// `$OSI` came at `now`: run if 3/4 period passed since the last.
    pub fn on_answer(&mut self, now: Duration) -> Option<Trigger> {
        self.run_if(now, 3, 4, Trigger::Answer)
    }

    /// The timer of [`Self::poll_timeout`] fired at `now` (a spurious call is a no-op).
    pub fn handle_timeout(&mut self, now: Duration) -> Option<Trigger> {
        self.run_if(now, 3, 2, Trigger::Fallback)
    }

    /// When the fallback is due; none before the first period: run one now.
    pub fn poll_timeout(&self) -> Option<Duration> {
        self.last.map(|t| t + self.period * 3 / 2)
    }

    fn run_if(&mut self, now: Duration, n: u32, d: u32, why: Trigger) -> Option<Trigger> {
        let due = self
            .last
            .is_none_or(|t| now.saturating_sub(t) >= self.period * n / d);
        due.then(|| {
            self.last = Some(now);
            why
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: Duration = Duration::from_millis(1000);

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn the_first_period_runs_at_once_on_either_trigger() {
        let s = PeriodScheduler::new(PERIOD);
        assert_eq!(s.poll_timeout(), None);
        assert_eq!(s.clone().handle_timeout(ms(0)), Some(Trigger::Fallback));
        assert_eq!(s.clone().on_answer(ms(0)), Some(Trigger::Answer));
    }

    #[test]
    fn answers_run_a_period_no_sooner_than_three_quarters_after_the_last() {
        let mut s = PeriodScheduler::new(PERIOD);
        assert_eq!(s.on_answer(ms(0)), Some(Trigger::Answer));
        assert_eq!(s.on_answer(ms(500)), None);
        assert_eq!(s.on_answer(ms(749)), None);
        assert_eq!(s.on_answer(ms(750)), Some(Trigger::Answer));
        assert_eq!(s.poll_timeout(), Some(ms(2250)));
    }

    #[test]
    fn the_fallback_runs_at_three_halves_and_a_spurious_timeout_does_nothing() {
        let mut s = PeriodScheduler::new(PERIOD);
        s.on_answer(ms(100));
        assert_eq!(s.poll_timeout(), Some(ms(1600)));
        assert_eq!(s.handle_timeout(ms(1599)), None);
        assert_eq!(
            s.poll_timeout(),
            Some(ms(1600)),
            "unchanged by a spurious call"
        );
        assert_eq!(s.handle_timeout(ms(1600)), Some(Trigger::Fallback));
        assert_eq!(s.poll_timeout(), Some(ms(3100)));
    }

    #[test]
    fn time_going_back_does_not_run_a_period() {
        let mut s = PeriodScheduler::new(PERIOD);
        s.on_answer(ms(5000));
        assert_eq!(s.on_answer(ms(1000)), None);
        assert_eq!(s.handle_timeout(ms(1000)), None);
    }

    /// The shell used to check for the fallback on a ticker of period/4 started with the run:
    /// the first tick at least 3/2 period after the last period.
    fn ticker_fallback(last: Duration) -> Duration {
        let tick = PERIOD / 4;
        let due = last + PERIOD * 3 / 2;
        let ticks = due.as_nanos().div_ceil(tick.as_nanos());
        Duration::from_nanos((ticks * tick.as_nanos()) as u64)
    }

    /// The behaviour that changed: the fallback comes at exactly 3/2 period after the last
    /// period, where the ticker ran it at the next tick, so it is now up to (not including) a
    /// quarter period sooner, and never later.
    #[test]
    fn the_fallback_comes_up_to_a_quarter_period_sooner_than_the_ticker_ran_it() {
        let mut earliest = Duration::MAX;
        let mut latest = Duration::ZERO;
        for last_ms in (0..1000).step_by(7) {
            let mut s = PeriodScheduler::new(PERIOD);
            s.on_answer(ms(last_ms));
            let fallback = s.poll_timeout().expect("armed");
            assert_eq!(s.handle_timeout(fallback), Some(Trigger::Fallback));
            let sooner = ticker_fallback(ms(last_ms)) - fallback;
            earliest = earliest.min(sooner);
            latest = latest.max(sooner);
        }
        assert_eq!(earliest, Duration::ZERO, "a period on a tick: as before");
        assert!(latest < PERIOD / 4 && latest > PERIOD / 5, "{latest:?}");
    }
}
