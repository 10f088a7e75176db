//! A process that tries a running fleet from outside the team, or from
//! inside with a member's certificate: for the tests of authentication and
//! access control, and for checking a deployment by hand. It connects as a
//! Zenoh client with the identity given and puts or listens on the run's
//! keys; what the router refuses shows as an error from
//! [`Probe::connect`] (authentication) or as nothing arriving and the
//! world's denial count ([`crate::denials`]) going up (access control).

use crate::{FleetError, FleetSettings, set_client_tls, zerr};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Who the probe claims to be.
#[derive(Debug, Clone)]
pub enum Identity {
    /// No certificate. With `ca`, a QUIC (TLS 1.3) client that trusts the
    /// run's authority but shows nothing; without, plain TCP.
    NoCertificate {
        /// The authority to trust.
        ca: Option<PathBuf>,
    },
    /// A QUIC (TLS 1.3) client trusting `ca` and showing the certificate `cert` with
    /// its key (a member's, or one of another authority).
    Certificate {
        /// The authority to trust.
        ca: PathBuf,
        /// The certificate shown.
        cert: PathBuf,
        /// Its private key.
        key: PathBuf,
    },
}

/// A connected probe.
pub struct Probe {
    session: zenoh::Session,
    settings: FleetSettings,
}

impl Probe {
    /// Connects to the run's router (`settings.endpoint`, its host and
    /// port) as `identity`, giving up after `timeout`.
    ///
    /// # Errors
    /// [`FleetError::Zenoh`] when the router does not take the connection
    /// (or nobody listens).
    pub fn connect(settings: &FleetSettings, identity: &Identity, timeout: Duration) -> Result<Self, FleetError> {
        let rest = settings.endpoint.split_once('/').map_or(settings.endpoint.as_str(), |(_, r)| r);
        let tls = !matches!(identity, Identity::NoCertificate { ca: None });
        let endpoint = format!("{}/{rest}", if tls { "quic" } else { "tcp" });
        let mut c = settings.base_config(false, &endpoint, timeout)?;
        match identity {
            Identity::NoCertificate { ca: None } => {}
            Identity::NoCertificate { ca: Some(ca) } => set_client_tls(&mut c, ca, None)?,
            Identity::Certificate { ca, cert, key } => set_client_tls(&mut c, ca, Some((cert, key)))?,
        }
        let session = zenoh::open(c).wait().map_err(zerr)?;
        Ok(Self { session, settings: settings.clone() })
    }

    /// Puts `payload` on the run's key `rest` (`agent/4/reply`, ...).
    /// Zenoh's put returns once the message is queued, so success says
    /// nothing of whether the router let it through. The put blocks on a
    /// full queue instead of dropping the message (Zenoh's default), so
    /// what a probe sends reaches every subscriber the router lets it
    /// reach, and a test can count it there.
    ///
    /// # Errors
    /// [`FleetError::Zenoh`] when the session is closed.
    pub fn put(&self, rest: &str, payload: Vec<u8>) -> Result<(), FleetError> {
        self.session
            .put(self.settings.key(rest), payload)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(zerr)
    }

    /// Subscribes to the run's key expression `rest` for `time`; how many
    /// samples came.
    ///
    /// # Errors
    /// [`FleetError::Zenoh`] when the subscription cannot be declared.
    pub fn listen(&self, rest: &str, time: Duration) -> Result<usize, FleetError> {
        let sub = self.session.declare_subscriber(self.settings.key(rest)).wait().map_err(zerr)?;
        let until = Instant::now() + time;
        let mut n = 0;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match sub.recv_timeout(left) {
                Ok(Some(_)) => n += 1,
                Ok(None) | Err(_) => break,
            }
        }
        Ok(n)
    }

    /// Subscribes to the run's key expression `rest` until a sample comes
    /// or `timeout` passes; whether one came.
    ///
    /// # Errors
    /// [`FleetError::Zenoh`] when the subscription cannot be declared.
    pub fn wait_for(&self, rest: &str, timeout: Duration) -> Result<bool, FleetError> {
        let sub = self.session.declare_subscriber(self.settings.key(rest)).wait().map_err(zerr)?;
        Ok(matches!(sub.recv_timeout(timeout), Ok(Some(_))))
    }

    /// Subscribes to the run's key expression `rest` and keeps the
    /// payloads of the first `count` samples (fewer if `timeout` passes).
    ///
    /// # Errors
    /// [`FleetError::Zenoh`] when the subscription cannot be declared.
    pub fn capture(&self, rest: &str, count: usize, timeout: Duration) -> Result<Vec<Vec<u8>>, FleetError> {
        let sub = self.session.declare_subscriber(self.settings.key(rest)).wait().map_err(zerr)?;
        let until = Instant::now() + timeout;
        let mut out = Vec::new();
        while out.len() < count
            && let Some(left) = until.checked_duration_since(Instant::now())
            && let Ok(Some(s)) = sub.recv_timeout(left)
        {
            out.push(s.payload().to_bytes().to_vec());
        }
        Ok(out)
    }

    /// Closes the session.
    pub fn close(self) {
        let _ = self.session.close().wait();
    }
}
