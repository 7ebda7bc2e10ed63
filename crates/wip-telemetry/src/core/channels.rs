//! The drill's channels in a file: which columns or topics carry the vent pressure, the hammer
//! pressure and the load cell ([`Channels`]), and the conversion of blocks to SI
//! ([`SiConverter`]).

use serde::{Deserialize, Serialize};

use crate::core::block::{Block, Header, Role};
use crate::core::error::ChannelError;
use crate::core::units::{si_factor, Quantity};

/// Converts blocks of a file to SI: pressures to gauge Pa, forces to N, by each channel's unit.
#[derive(Debug, Clone, PartialEq)]
pub struct SiConverter {
    /// Per channel: `si = (x + offset) * scale`.
    factors: Vec<(f64, f64)>,
}

impl SiConverter {
    /// Fails on a channel whose unit is unknown (or missing).
    pub fn new(header: &Header) -> Result<Self, ChannelError> {
        let factors = header
            .channels
            .iter()
            .map(|c| si_factor(&c.unit).map(|(_, scale, offset)| (scale, offset)))
            .collect::<Result<_, _>>()?;
        Ok(Self { factors })
    }

    pub fn convert(&self, b: &Block) -> Block {
        Block {
            t0_ns: b.t0_ns,
            values: b
                .values
                .iter()
                .zip(&self.factors)
                .map(|(v, (s, o))| v.iter().map(|x| (x + o) * s).collect())
                .collect(),
        }
    }
}

/// A channel's name (CSV column or MCAP topic) and unit, overriding the file's.
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
}

/// Where a file keeps the drill's channels, when it does not use the standard names
/// (`p_vent_psig`, `p_hammer_psig`, `f_load_n` or their topics).
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Channels {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vent: Option<ChannelMap>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hammer: Option<ChannelMap>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load: Option<ChannelMap>,
}

/// A drill channel found in a file: its index in the blocks and its conversion to SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mapped {
    pub index: usize,
    /// `si = (x + offset) * scale`: gauge Pa for a pressure, N for a force.
    pub scale: f64,
    pub offset: f64,
}

impl Channels {
    /// The mapping of `role`, if one is given.
    pub fn get(&self, role: Role) -> Option<&ChannelMap> {
        match role {
            Role::Vent => self.vent.as_ref(),
            Role::Hammer => self.hammer.as_ref(),
            Role::Load => self.load.as_ref(),
        }
    }

    /// The channel carrying `role` in a file with `header`, with its unit checked (a pressure
    /// for the vent and hammer, a force for the load cell). `Ok(None)` when an optional channel
    /// (the load cell, not mapped explicitly) is absent.
    pub fn resolve(&self, header: &Header, role: Role) -> Result<Option<Mapped>, ChannelError> {
        let map = self.get(role);
        let optional = role == Role::Load;
        let index = match header.role_index(role, map.and_then(|m| m.name.as_deref())) {
            Ok(i) => i,
            Err(_) if optional && map.is_none() => return Ok(None),
            Err(e) => return Err(e),
        };
        let name = &header.channels[index].name;
        let unit = map
            .and_then(|m| m.unit.as_deref())
            .unwrap_or(header.channels[index].unit.as_str());
        let (q, scale, offset) = si_factor(unit).map_err(|e| ChannelError::Unit {
            role: role.label(),
            name: name.clone(),
            error: Box::new(e),
        })?;
        let want = if role == Role::Load {
            Quantity::Force
        } else {
            Quantity::Pressure
        };
        if q != want {
            return Err(ChannelError::WrongQuantity {
                role: role.label(),
                name: name.clone(),
                unit: unit.to_string(),
                wanted: if want == Quantity::Force {
                    "force"
                } else {
                    "pressure"
                },
            });
        }
        Ok(Some(Mapped {
            index,
            scale,
            offset,
        }))
    }
}
