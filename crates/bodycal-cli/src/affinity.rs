//! `--cpu N`: the live solve's thread pinned to one CPU, so that it wakes
//! for each frame on the core whose caches still hold the solver (a thread
//! the scheduler moves wakes on a cold core).

use anyhow::bail;

/// CPU `cpu` if this process may run on it; `flag` names the option in
/// the message.
pub fn check(cpu: usize, flag: &str) -> anyhow::Result<core_affinity::CoreId> {
    let Some(ids) = core_affinity::get_core_ids() else {
        bail!("{flag} {cpu}: this system does not say which CPUs the process may use");
    };
    let Some(&id) = ids.iter().find(|c| c.id == cpu) else {
        let list = ids.iter().map(|c| c.id.to_string()).collect::<Vec<_>>().join(", ");
        bail!("{flag} {cpu}: not a CPU this process may use ({list})");
    };
    Ok(id)
}

/// Pins the calling thread to `id` (from [`check`]).
pub fn pin(id: core_affinity::CoreId, flag: &str) -> anyhow::Result<()> {
    if !core_affinity::set_for_current(id) {
        bail!("{flag} {}: the system refused to pin the thread to it", id.id);
    }
    Ok(())
}
