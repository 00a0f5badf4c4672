//! A MAVLink endpoint address as rust-mavlink writes it (`udpin:0.0.0.0:14550`,
//! `tcpout:[::1]:5760`, …): parsed once, in [`crate::LinkSpec`] and in the simulated vehicle's
//! configuration, and carried typed from there.

use std::fmt;
use std::str::FromStr;

/// The schemes rust-mavlink's `connect` takes (and this crate opens).
pub const MAVLINK_SCHEMES: [&str; 5] = ["udpin", "udpout", "udpbcast", "tcpin", "tcpout"];

/// A parsed MAVLink address: the scheme and `host:port` (an IPv6 host in brackets).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// Listen for datagrams on this address, answer whoever sent (udpin).
    UdpIn(String),
    /// Send datagrams to this address from an ephemeral port (udpout).
    UdpOut(String),
    /// Broadcast datagrams to this address (udpbcast).
    UdpBcast(String),
    /// Accept TCP clients on this address (tcpin).
    TcpIn(String),
    /// Connect to a TCP server (tcpout).
    TcpOut(String),
}

/// Why a string is not a MAVLink address.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    /// No `scheme:` in front.
    #[error("MAVLink address {text:?}: expected <scheme>:<host>:<port>")]
    NoScheme {
        /// The string given.
        text: String,
    },
    /// The part after the scheme is not `host:port` with a port 0..65535.
    #[error("MAVLink address {text:?}: expected <scheme>:<host>:<port> with a port 0..65535")]
    BadHostPort {
        /// The string given.
        text: String,
    },
    /// A scheme rust-mavlink does not have.
    #[error(
        "MAVLink address {text:?}: scheme {scheme:?} is not udpin, udpout, udpbcast, tcpin or tcpout"
    )]
    UnknownScheme {
        /// The string given.
        text: String,
        /// Its scheme.
        scheme: String,
    },
}

impl Address {
    /// Parses `udpin:HOST:PORT` and the other forms; the port is what follows the last `:`, so
    /// an IPv6 host (`udpin:[::1]:14550`) is accepted.
    pub fn parse(s: &str) -> Result<Address, AddressError> {
        let (scheme, rest) = s
            .split_once(':')
            .ok_or_else(|| AddressError::NoScheme { text: s.to_owned() })?;
        let ok = rest
            .rsplit_once(':')
            .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok());
        if !ok {
            return Err(AddressError::BadHostPort { text: s.to_owned() });
        }
        let a = rest.to_owned();
        Ok(match scheme {
            "udpin" => Address::UdpIn(a),
            "udpout" => Address::UdpOut(a),
            "udpbcast" => Address::UdpBcast(a),
            "tcpin" => Address::TcpIn(a),
            "tcpout" => Address::TcpOut(a),
            _ => {
                return Err(AddressError::UnknownScheme {
                    text: s.to_owned(),
                    scheme: scheme.to_owned(),
                });
            }
        })
    }

    /// The scheme (`udpin`, …).
    pub fn scheme(&self) -> &'static str {
        match self {
            Address::UdpIn(_) => "udpin",
            Address::UdpOut(_) => "udpout",
            Address::UdpBcast(_) => "udpbcast",
            Address::TcpIn(_) => "tcpin",
            Address::TcpOut(_) => "tcpout",
        }
    }

    /// `host:port`.
    pub fn host_port(&self) -> &str {
        match self {
            Address::UdpIn(a)
            | Address::UdpOut(a)
            | Address::UdpBcast(a)
            | Address::TcpIn(a)
            | Address::TcpOut(a) => a,
        }
    }
}

impl FromStr for Address {
    type Err = AddressError;

    fn from_str(s: &str) -> Result<Address, AddressError> {
        Address::parse(s)
    }
}

impl fmt::Display for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.scheme(), self.host_port())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_bad_ones_say_what_is_expected() {
        for s in [
            "udpin:0.0.0.0:14550",
            "udpout:127.0.0.1:14550",
            "udpbcast:192.168.2.255:14550",
            "tcpin:0.0.0.0:5760",
            "tcpout:[::1]:5760",
            "udpin:[::1]:14550",
        ] {
            let a = Address::parse(s).unwrap();
            assert_eq!(a.to_string(), s);
            assert_eq!(s.parse::<Address>().unwrap(), a);
        }
        assert_eq!(
            Address::parse("tcpout:127.0.0.1:5760").unwrap(),
            Address::TcpOut("127.0.0.1:5760".into())
        );
        assert!(matches!(
            Address::parse("udp:1.2.3.4:5"),
            Err(AddressError::UnknownScheme { scheme, .. }) if scheme == "udp"
        ));
        assert!(matches!(
            Address::parse("udpin:14550"),
            Err(AddressError::BadHostPort { .. })
        ));
        assert!(matches!(
            Address::parse("udpin:h:99999"),
            Err(AddressError::BadHostPort { .. })
        ));
        assert!(matches!(
            Address::parse("14550"),
            Err(AddressError::NoScheme { .. })
        ));
        let e = |s: &str| Address::parse(s).unwrap_err().to_string();
        assert!(e("udp:1.2.3.4:5").contains("scheme \"udp\" is not udpin"));
        assert!(e("udpin:14550").contains("<host>:<port>"));
        assert!(e("udpin:h:99999").contains("port 0..65535"));
    }
}
