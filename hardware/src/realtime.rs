//! Real-time requests for the thread that runs the loop: SCHED_FIFO scheduling, locked memory
//! and (at default priority) a 1 ns timer slack.
//!
//! Each is a request the operating system may refuse: SCHED_FIFO needs CAP_SYS_NICE or an
//! RLIMIT_RTPRIO (`ulimit -r`) of at least the priority; locking needs CAP_IPC_LOCK or an
//! RLIMIT_MEMLOCK (`ulimit -l`) above the process's size. The loop runs either way (its watchdog
//! defaults hold at default priority), and [`RealtimeStatus`] says what was granted and why not,
//! so `microassist run` can print it.
//!
//! Why each helps:
//! - SCHED_FIFO: no time-sharing process preempts the loop, and its wake-up is not delayed
//!   behind one; at default priority a busy machine delays wake-ups by milliseconds.
//! - `mlockall(MCL_CURRENT)`: a page the loop touches is never paged out and faulted back in
//!   during a period. Current pages only: the loop allocates nothing once built, and
//!   `MCL_FUTURE` would make any later allocation of any thread fail (and abort) once the lock
//!   limit is reached.
//! - Timer slack: Linux lets a time-sharing thread's sleep end up to 50 µs late by default so
//!   it can batch wake-ups; 1 ns asks for the timer's own precision. (SCHED_FIFO threads have no
//!   slack.)

use serde::Serialize;

use crate::config::{RealtimeConfig, Scheduling};

/// What [`enter`] asked for and what the operating system granted.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RealtimeStatus {
    /// The policy the loop's thread runs under: `SCHED_FIFO <priority>` or `SCHED_OTHER`.
    pub scheduling: String,
    /// SCHED_FIFO was asked for and granted.
    pub realtime_granted: bool,
    /// Why SCHED_FIFO was refused (the operating system's error), if it was asked for.
    pub realtime_refused: Option<String>,
    /// The process's memory is locked.
    pub memory_locked: bool,
    /// Why locking was refused, if it was asked for.
    pub memory_lock_refused: Option<String>,
    /// The thread's timer slack, ns, where the operating system reports one.
    pub timer_slack_ns: Option<u64>,
}

impl RealtimeStatus {
    /// One line for people: what runs, and what was refused.
    pub fn summary(&self) -> String {
        let mut s = self.scheduling.clone();
        if let Some(why) = &self.realtime_refused {
            s.push_str(&format!(" (SCHED_FIFO refused: {why})"));
        }
        s.push_str(if self.memory_locked {
            ", memory locked"
        } else {
            ", memory not locked"
        });
        if let Some(why) = &self.memory_lock_refused {
            s.push_str(&format!(" (refused: {why})"));
        }
        if let Some(ns) = self.timer_slack_ns {
            s.push_str(&format!(", timer slack {ns} ns"));
        }
        s
    }
}

/// Applies `cfg` to the calling thread (scheduling, timer slack) and the process (memory lock).
/// Call it on the thread that will run the loop, after the loop is built (so the memory lock
/// covers every buffer the loop uses). Threads the caller starts afterwards inherit the policy.
pub fn enter(cfg: &RealtimeConfig) -> RealtimeStatus {
    let mut st = RealtimeStatus {
        scheduling: "SCHED_OTHER".to_owned(),
        ..RealtimeStatus::default()
    };
    if cfg.scheduling == Scheduling::Fifo {
        match set_fifo(cfg.priority) {
            Ok(()) => {
                st.realtime_granted = true;
                st.scheduling = format!("SCHED_FIFO {}", cfg.priority);
            }
            Err(why) => st.realtime_refused = Some(why.to_string()),
        }
    }
    if !st.realtime_granted {
        // Best effort: a refusal leaves the default 50 µs, which the spin tail absorbs.
        let _ = os::set_timer_slack_1ns();
    }
    st.timer_slack_ns = os::timer_slack_ns();
    if cfg.lock_memory {
        match os::lock_current_memory() {
            Ok(()) => st.memory_locked = true,
            Err(why) => st.memory_lock_refused = Some(why.to_string()),
        }
    }
    st
}

/// Why a real-time request was refused; [`RealtimeStatus`] keeps its text.
#[derive(Debug, thiserror::Error)]
enum RealtimeError {
    /// The SCHED_FIFO priority is outside the range the scheduler accepts.
    #[error("{message}")]
    PriorityOutOfRange {
        /// The priority asked for.
        priority: u8,
        /// The thread-priority crate's description of the range.
        message: String,
    },
    /// The operating system refused SCHED_FIFO with an errno.
    #[error("{}", os::describe_errno(*code))]
    SchedulerOs {
        /// The errno.
        code: i32,
    },
    /// The thread-priority crate refused SCHED_FIFO for another reason.
    #[error(transparent)]
    Scheduler(thread_priority::Error),
    /// `mlockall` was refused with an errno.
    #[cfg(target_os = "linux")]
    #[error("{}", os::describe_lock_errno(*code))]
    MemoryLock {
        /// The errno.
        code: i32,
    },
    /// Memory locking is not implemented on this operating system.
    #[cfg(not(target_os = "linux"))]
    #[error("memory locking is implemented for Linux only")]
    MemoryLockUnsupported,
}

fn set_fifo(priority: u8) -> Result<(), RealtimeError> {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    let value = ThreadPriorityValue::try_from(priority)
        .map_err(|message| RealtimeError::PriorityOutOfRange { priority, message })?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| match e {
        thread_priority::Error::OS(code) => RealtimeError::SchedulerOs { code },
        other => RealtimeError::Scheduler(other),
    })
}

#[cfg(target_os = "linux")]
mod os {
    use nix::errno::Errno;
    use nix::sys::mman::{MlockAllFlags, mlockall};

    pub fn describe_errno(code: i32) -> String {
        let e = Errno::from_raw(code);
        let hint = match e {
            Errno::EPERM => " (needs CAP_SYS_NICE or `ulimit -r` ≥ the priority)",
            _ => "",
        };
        format!("{e:?}: {}{hint}", e.desc())
    }

    pub fn describe_lock_errno(code: i32) -> String {
        let e = Errno::from_raw(code);
        let hint = match e {
            Errno::ENOMEM | Errno::EPERM => {
                " (needs CAP_IPC_LOCK or `ulimit -l` above the process's size)"
            }
            _ => "",
        };
        format!("{e:?}: {}{hint}", e.desc())
    }

    pub(super) fn lock_current_memory() -> Result<(), super::RealtimeError> {
        mlockall(MlockAllFlags::MCL_CURRENT)
            .map_err(|e| super::RealtimeError::MemoryLock { code: e as i32 })
    }

    pub fn set_timer_slack_1ns() -> Result<(), Errno> {
        nix::sys::prctl::set_timerslack(1)
    }

    pub fn timer_slack_ns() -> Option<u64> {
        nix::sys::prctl::get_timerslack()
            .ok()
            .and_then(|v| u64::try_from(v).ok())
    }
}

#[cfg(not(target_os = "linux"))]
mod os {
    pub fn describe_errno(code: i32) -> String {
        format!("operating system error {code}")
    }

    pub(super) fn lock_current_memory() -> Result<(), super::RealtimeError> {
        Err(super::RealtimeError::MemoryLockUnsupported)
    }

    pub fn set_timer_slack_1ns() -> Result<(), ()> {
        Err(())
    }

    pub fn timer_slack_ns() -> Option<u64> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whatever the machine grants, the status is consistent with the request and names every
    /// refusal; asking for nothing changes nothing but the timer slack.
    #[test]
    fn status_reports_what_was_asked_and_granted() {
        // On its own thread: the test harness's threads keep their policy.
        let st = std::thread::spawn(|| {
            enter(&RealtimeConfig {
                scheduling: Scheduling::Default,
                priority: 20,
                lock_memory: false,
            })
        })
        .join()
        .unwrap_or_default();
        assert_eq!(st.scheduling, "SCHED_OTHER");
        assert!(!st.realtime_granted && st.realtime_refused.is_none());
        assert!(!st.memory_locked && st.memory_lock_refused.is_none());
        if cfg!(target_os = "linux") {
            assert_eq!(st.timer_slack_ns, Some(1));
        }
        let st = std::thread::spawn(|| {
            enter(&RealtimeConfig {
                scheduling: Scheduling::Fifo,
                priority: 20,
                lock_memory: false,
            })
        })
        .join()
        .unwrap_or_default();
        assert_eq!(st.realtime_granted, st.realtime_refused.is_none(), "{st:?}");
        assert_eq!(
            st.realtime_granted,
            st.scheduling == "SCHED_FIFO 20",
            "{st:?}"
        );
        assert!(st.summary().starts_with(&st.scheduling));
    }
}
