//! The world's count of what its router's access control denied.
//!
//! Zenoh reports each decision of its access control as a `trace` event of
//! the module [`ACL_TARGET`] ("... is unauthorized to put on KEY"), and
//! drops the message it denies. [`install`] puts a `tracing` subscriber in
//! the process that listens to that module alone (every other event is off
//! at its call site, so the rest of Zenoh's logging costs nothing), counts
//! the denials, and writes the first [`LOGGED`] of them on standard error.
//! Which call sites are denials is learnt from the first event of each
//! (its message says "unauthorized"), so later events of an allowing call
//! site are dismissed without formatting.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use tracing::callsite::Identifier;
use tracing::subscriber::Interest;
use tracing::{Event, Metadata, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt as _};

/// The module whose events are access-control decisions.
pub const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// Denials written on standard error before the rest are only counted.
pub const LOGGED: u64 = 20;

static DENIED: AtomicU64 = AtomicU64::new(0);

/// Denials counted in this process since it started (0 until [`install`]).
pub fn denied() -> u64 {
    DENIED.load(Ordering::Relaxed)
}

/// Starts counting (idempotent). Whether the counter is in place: `false`
/// when another global `tracing` subscriber was there first.
pub fn install() -> bool {
    static INSTALLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INSTALLED.get_or_init(|| {
        let subscriber = tracing_subscriber::registry().with(DenialLayer::default());
        tracing::subscriber::set_global_default(subscriber).is_ok()
    })
}

/// What the events of one call site are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Site {
    /// An allowed message (or anything else): dismissed.
    Other,
    /// "caching permissions for `KEY`": Zenoh works out every kind of
    /// message's permission for a key at once, when the key is declared;
    /// the decisions that follow on the thread are not messages.
    Caching,
    /// A message denied by a decision made for it.
    Denied,
    /// A message denied by a decision cached for its key.
    DeniedCached,
}

#[derive(Default)]
struct DenialLayer {
    sites: Mutex<HashMap<Identifier, Site>>,
}

thread_local! {
    /// The key whose permissions this thread is caching, if any.
    static CACHING: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

fn watched(meta: &Metadata<'_>) -> bool {
    meta.is_event() && meta.target().starts_with(ACL_TARGET)
}

fn message(event: &Event<'_>) -> String {
    let mut m = Message(String::new());
    event.record(&mut m);
    m.0
}

struct Message(String);

impl tracing::field::Visit for Message {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

fn classify(text: &str) -> Site {
    if text.contains("caching permissions") {
        Site::Caching
    } else if text.contains("unauthorized") || text.contains("authorization error") {
        if text.starts_with("Using cached result") { Site::DeniedCached } else { Site::Denied }
    } else {
        Site::Other
    }
}

/// The key a decision's message names last (`... on KEY`, or
/// `` `KEY` `` for the caching note).
fn key_of(text: &str) -> &str {
    if let Some(rest) = text.split('`').nth(1) {
        return rest;
    }
    text.rsplit(" on ").next().unwrap_or("").split(':').next().unwrap_or("").trim()
}

impl<S: Subscriber> Layer<S> for DenialLayer {
    fn register_callsite(&self, meta: &'static Metadata<'static>) -> Interest {
        if watched(meta) { Interest::always() } else { Interest::never() }
    }

    fn enabled(&self, meta: &Metadata<'_>, _: Context<'_, S>) -> bool {
        watched(meta)
    }

    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let id = event.metadata().callsite();
        let known = self.sites.lock().map(|s| s.get(&id).copied()).unwrap_or(Some(Site::Other));
        if known == Some(Site::Other) {
            return;
        }
        let text = message(event);
        let site = known.unwrap_or_else(|| classify(&text));
        if known.is_none()
            && let Ok(mut s) = self.sites.lock()
        {
            s.insert(id, site);
        }
        let counted = match site {
            Site::Other => false,
            Site::Caching => {
                CACHING.with(|c| *c.borrow_mut() = Some(key_of(&text).to_string()));
                false
            }
            Site::DeniedCached => true,
            // a decision for the key being cached is no message
            Site::Denied => !CACHING.with(|c| c.borrow().as_deref() == Some(key_of(&text))),
        };
        if !counted {
            return;
        }
        CACHING.with(|c| *c.borrow_mut() = None);
        let count = DENIED.fetch_add(1, Ordering::Relaxed) + 1;
        if count <= LOGGED {
            eprintln!("access control denied: {text}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_kind_and_key_of_zenoh_decisions() {
        let caching = "ACL (ingress): caching permissions for `swarmtrack/run/agent/1/tick` ...";
        assert_eq!(classify(caching), Site::Caching);
        assert_eq!(key_of(caching), "swarmtrack/run/agent/1/tick");
        let direct = "8eba on Interface(lo)+CertCommonName(agent-1)+Transport(Tls)+8eba is unauthorized to Put (ingress) on swarmtrack/run/agent/0/inbox/4";
        assert_eq!(classify(direct), Site::Denied);
        assert_eq!(key_of(direct), "swarmtrack/run/agent/0/inbox/4");
        let cached = "Using cached result: 8eba is unauthorized to Put (ingress) on swarmtrack/run/stop";
        assert_eq!(classify(cached), Site::DeniedCached);
        let allowed = "8eba on X is authorized to Put (ingress) on swarmtrack/run/agent/1/reply";
        assert_eq!(classify(allowed), Site::Other);
        let error = "8eba on X has an authorization error to Put (ingress) on swarmtrack/run/stop: bad";
        assert_eq!(classify(error), Site::Denied);
        assert_eq!(key_of(error), "swarmtrack/run/stop");
    }
}
