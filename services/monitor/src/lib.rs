//! Livestock analytics over track lists, with no IO: per animal, time in each configured zone
//! (polygons such as the feeding alley, cubicles, water trough), lying versus standing time
//! from class ids, distance moved, and alerts (lying too long, no feeding visit for too long).
//! The binary feeds it from `gentrack/<camera>/tracks` and writes JSON lines.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A named zone: a simple polygon in image pixels.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    /// Zone name, e.g. "feeding-alley".
    pub name: String,
    /// What the zone is for: `feeding` visits reset the no-feeding alert.
    #[serde(default)]
    pub kind: ZoneKind,
    /// Vertices (x, y), at least three.
    pub polygon: Vec<[f64; 2]>,
}

/// What a zone is for.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ZoneKind {
    Feeding,
    Cubicle,
    Water,
    #[default]
    Other,
}

/// Monitor settings (the `[monitor]` part of the configuration file).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Class id that means lying; every other class counts as standing.
    #[serde(default = "default_lying")]
    pub lying_class: i32,
    /// Alert when an animal has been lying this long without a break (minutes).
    #[serde(default = "default_lying_minutes")]
    pub max_lying_minutes: f64,
    /// Alert when an animal has not visited a feeding zone for this long (hours).
    #[serde(default = "default_feeding_hours")]
    pub max_hours_without_feeding: f64,
    /// An animal unseen this long is considered gone and its record is closed (seconds).
    #[serde(default = "default_gone")]
    pub gone_after_s: f64,
    /// An animal counts as present now when a detection backed it this recently (seconds):
    /// long enough to bridge a detector missing it for a few frames, short enough that an id
    /// the tracker replaced stops counting soon.
    #[serde(default = "default_present")]
    pub present_s: f64,
    /// Entering or leaving a zone counts only after the animal has been inside (or outside)
    /// this long without a break (seconds), so a box jittering on a zone's edge does not
    /// flicker in and out. The stay is timed from the first moment inside.
    #[serde(default = "default_dwell")]
    pub zone_dwell_s: f64,
    /// Pixels per metre in the camera's image, if known: distances are then reported in metres.
    #[serde(default)]
    pub pixels_per_metre: Option<f64>,
    /// Zones.
    #[serde(default)]
    pub zones: Vec<Zone>,
}

fn default_lying() -> i32 {
    2
}
fn default_lying_minutes() -> f64 {
    90.0
}
fn default_feeding_hours() -> f64 {
    6.0
}
fn default_gone() -> f64 {
    60.0
}
fn default_present() -> f64 {
    2.0
}
fn default_dwell() -> f64 {
    1.0
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            lying_class: default_lying(),
            max_lying_minutes: default_lying_minutes(),
            max_hours_without_feeding: default_feeding_hours(),
            gone_after_s: default_gone(),
            present_s: default_present(),
            zone_dwell_s: default_dwell(),
            pixels_per_metre: None,
            zones: Vec::new(),
        }
    }
}

/// What is wrong with monitor settings: each variant names the field or zone.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    #[error("{field} must be a finite value > 0")]
    NotPositive { field: &'static str },
    #[error("{field} must be a finite value >= 0")]
    Negative { field: &'static str },
    #[error("zone '{zone}': a polygon needs at least 3 points")]
    TooFewPoints { zone: String },
    #[error("zone '{zone}': coordinates must be finite")]
    NonFinite { zone: String },
}

impl Settings {
    /// Checks values; the error names the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        for (field, v) in [
            ("max_lying_minutes", self.max_lying_minutes),
            ("max_hours_without_feeding", self.max_hours_without_feeding),
            ("gone_after_s", self.gone_after_s),
            ("present_s", self.present_s),
        ] {
            if !positive(v) {
                return Err(SettingsError::NotPositive { field });
            }
        }
        if !(self.zone_dwell_s.is_finite() && self.zone_dwell_s >= 0.0) {
            return Err(SettingsError::Negative { field: "zone_dwell_s" });
        }
        if self.pixels_per_metre.is_some_and(|v| !positive(v)) {
            return Err(SettingsError::NotPositive { field: "pixels_per_metre" });
        }
        for z in &self.zones {
            if z.polygon.len() < 3 {
                return Err(SettingsError::TooFewPoints { zone: z.name.clone() });
            }
            if z.polygon.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SettingsError::NonFinite { zone: z.name.clone() });
            }
        }
        Ok(())
    }
}

/// True when (x, y) lies inside the polygon (even-odd rule).
pub fn inside(poly: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let [xi, yi] = poly[i];
        let [xj, yj] = poly[(i + n - 1) % n];
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            c = !c;
        }
    }
    c
}

/// One observed animal in a track list: id, box centre (x, y), box size, class id, and whether
/// the tracker matched a detection to it in this list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    pub id: u64,
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
    pub class_id: i32,
    /// A detection backs the box (a strong or new track); false for a track the tracker
    /// carries on its motion alone (weak), which may have drifted off its animal.
    pub matched: bool,
}

impl From<&gentrack::TrackOutput> for Sighting {
    fn from(t: &gentrack::TrackOutput) -> Self {
        let b = t.bbox;
        Sighting {
            id: t.id,
            x: b.u,
            y: b.v,
            w: b.w,
            h: b.h,
            class_id: t.class_id,
            matched: t.state != gentrack::TrackState::Weak,
        }
    }
}

impl From<&gentrack_wire::WireTrack> for Sighting {
    fn from(t: &gentrack_wire::WireTrack) -> Self {
        Sighting {
            id: t.id,
            x: t.x + t.w / 2.0,
            y: t.y + t.h / 2.0,
            w: t.w,
            h: t.h,
            class_id: t.class_id,
            matched: t.state != gentrack_wire::TRACK_WEAK,
        }
    }
}

/// Everything known about one animal.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Animal {
    pub id: u64,
    pub first_seen_s: f64,
    pub last_seen_s: f64,
    pub lying_s: f64,
    pub standing_s: f64,
    pub distance_px: f64,
    /// Distance in metres, when the camera's `pixels_per_metre` is set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
    pub zone_s: BTreeMap<String, f64>,
    pub feeding_visits: u32,
    #[serde(skip)]
    lying_since: Option<f64>,
    #[serde(skip)]
    last_feeding_s: f64,
    #[serde(skip)]
    last_pos: (f64, f64),
    #[serde(skip)]
    last_size: (f64, f64),
    /// A newer id took over where this one was last seen: the tracker lost this animal and
    /// found it again under a new id, so it no longer counts as present.
    #[serde(skip)]
    replaced: bool,
    /// When `replaced` was set.
    #[serde(skip)]
    replaced_s: f64,
    /// The newer id that took over, while `replaced`.
    #[serde(skip)]
    replaced_by: Option<u64>,
    /// The match before the last one (`last_matched_s`).
    #[serde(skip)]
    prev_matched_s: f64,
    /// Lists in which a detection backed this id, and the last time, place and size one did:
    /// what counts for presence (see [`Monitor::summary`]).
    #[serde(skip)]
    matches: u32,
    #[serde(skip)]
    last_matched_s: f64,
    #[serde(skip)]
    matched_pos: (f64, f64),
    #[serde(skip)]
    matched_size: (f64, f64),
    #[serde(skip)]
    zones_now: Vec<bool>,
    /// Per zone, since when the animal has been on the other side of it than `zones_now` says.
    #[serde(skip)]
    zone_changed: Vec<Option<f64>>,
    #[serde(skip)]
    lying_alerted: bool,
    #[serde(skip)]
    feeding_alerted: bool,
}

impl Animal {
    /// Whether `(x, y)` lies within this animal's own box of where a detection last backed it.
    fn holds(&self, (x, y): (f64, f64)) -> bool {
        (self.matched_pos.0 - x).abs() <= self.matched_size.0 && (self.matched_pos.1 - y).abs() <= self.matched_size.1
    }

    /// The newer id `by` took over this animal at `t_s`: this id stops counting.
    fn replace_by(&mut self, by: u64, t_s: f64) {
        self.replaced = true;
        self.replaced_s = t_s;
        self.replaced_by = Some(by);
    }
}

/// Something worth a line of output.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// An animal appeared.
    Arrived { t_s: f64, id: u64 },
    /// An animal entered a zone.
    EnteredZone { t_s: f64, id: u64, zone: String },
    /// An animal left a zone.
    LeftZone { t_s: f64, id: u64, zone: String, stayed_s: f64 },
    /// Lying longer than allowed.
    LyingTooLong { t_s: f64, id: u64, lying_min: f64 },
    /// No feeding visit for longer than allowed.
    NoFeeding { t_s: f64, id: u64, hours: f64 },
    /// Unseen long enough to be considered gone; its final record.
    Gone { t_s: f64, animal: Box<Animal> },
}

/// The herd at a moment.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct HerdSummary {
    pub t_s: f64,
    /// Animals present now (see `Settings::present_s`).
    pub animals: usize,
    /// Records still open: animals present and those unseen for less than `gone_after_s`.
    pub followed: usize,
    pub lying_now: usize,
    pub zone_occupancy: BTreeMap<String, usize>,
    pub per_animal: Vec<Animal>,
}

/// The monitor's state.
#[derive(Debug, Clone)]
pub struct Monitor {
    settings: Settings,
    animals: BTreeMap<u64, Animal>,
    last_t: Option<f64>,
    zone_entered: BTreeMap<(u64, usize), f64>,
}

impl Monitor {
    /// A monitor with validated settings.
    pub fn new(settings: Settings) -> Result<Self, SettingsError> {
        settings.validate()?;
        Ok(Monitor { settings, animals: BTreeMap::new(), last_t: None, zone_entered: BTreeMap::new() })
    }

    /// Takes one track list observed at time `t_s` (seconds, any monotonic origin). Time
    /// between lists is credited to each animal seen in the new list, by its state then.
    pub fn update(&mut self, t_s: f64, seen: &[Sighting]) -> Vec<Event> {
        let mut ev = Vec::new();
        let dt = self.last_t.map(|l| (t_s - l).clamp(0.0, 5.0)).unwrap_or(0.0);
        self.last_t = Some(t_s);
        let s = &self.settings;
        let mut arrived = Vec::new();
        let mut taken_back = Vec::new();
        for o in seen {
            let new = !self.animals.contains_key(&o.id);
            let a = self.animals.entry(o.id).or_insert_with(|| Animal {
                id: o.id,
                first_seen_s: t_s,
                last_seen_s: t_s,
                last_feeding_s: t_s,
                last_pos: (o.x, o.y),
                zones_now: vec![false; s.zones.len()],
                zone_changed: vec![None; s.zones.len()],
                distance_m: s.pixels_per_metre.map(|_| 0.0),
                ..Default::default()
            });
            if new {
                ev.push(Event::Arrived { t_s, id: o.id });
            } else {
                let step = dt.min(t_s - a.last_seen_s);
                if o.class_id == s.lying_class {
                    a.lying_s += step;
                } else {
                    a.standing_s += step;
                }
                for (k, z) in s.zones.iter().enumerate() {
                    if a.zones_now[k] {
                        *a.zone_s.entry(z.name.clone()).or_insert(0.0) += step;
                    }
                }
                let d = ((o.x - a.last_pos.0).powi(2) + (o.y - a.last_pos.1).powi(2)).sqrt();
                a.distance_px += d;
                if let (Some(m), Some(ppm)) = (a.distance_m.as_mut(), s.pixels_per_metre) {
                    *m += d / ppm;
                }
            }
            a.last_seen_s = t_s;
            a.last_pos = (o.x, o.y);
            a.last_size = (o.w, o.h);
            if o.matched {
                a.prev_matched_s = if a.matches > 0 { a.last_matched_s } else { f64::NEG_INFINITY };
                a.matches = a.matches.saturating_add(1);
                a.last_matched_s = t_s;
                // Matched in two lists within `present_s` after it was replaced, it is an animal
                // of its own after all. One match is not enough: a lost track coasting on
                // picks up a false detection or a neighbour's now and then.
                if a.replaced && a.prev_matched_s > a.replaced_s && t_s - a.prev_matched_s <= s.present_s {
                    a.replaced = false;
                    if let Some(by) = a.replaced_by.take() {
                        taken_back.push((o.id, by));
                    }
                }
                a.matched_pos = (o.x, o.y);
                a.matched_size = (o.w, o.h);
            }
            if new {
                arrived.push((o.id, o.x, o.y));
            }
            // Lying streaks.
            if o.class_id == s.lying_class {
                let since = *a.lying_since.get_or_insert(t_s);
                let mins = (t_s - since) / 60.0;
                if mins > s.max_lying_minutes && !a.lying_alerted {
                    a.lying_alerted = true;
                    ev.push(Event::LyingTooLong { t_s, id: o.id, lying_min: mins });
                }
            } else {
                a.lying_since = None;
                a.lying_alerted = false;
            }
            // Zones, with a dwell: a side counts once the animal has stayed on it long enough.
            for (k, z) in s.zones.iter().enumerate() {
                let raw = inside(&z.polygon, o.x, o.y);
                let since = if raw == a.zones_now[k] {
                    a.zone_changed[k] = None;
                    None
                } else {
                    Some(*a.zone_changed[k].get_or_insert(t_s))
                };
                let flip = since.filter(|&t0| t_s - t0 >= s.zone_dwell_s);
                if let Some(t0) = flip {
                    a.zone_changed[k] = None;
                    a.zones_now[k] = raw;
                    // Zone time went by the side counted until now; put right what the dwell
                    // credited to the wrong side.
                    let late = t_s - t0;
                    let zs = a.zone_s.entry(z.name.clone()).or_insert(0.0);
                    *zs = if raw { *zs + late } else { (*zs - late).max(0.0) };
                    if raw {
                        self.zone_entered.insert((o.id, k), t0);
                        ev.push(Event::EnteredZone { t_s: t0, id: o.id, zone: z.name.clone() });
                        if z.kind == ZoneKind::Feeding {
                            a.feeding_visits += 1;
                        }
                    } else {
                        let entered = self.zone_entered.remove(&(o.id, k)).unwrap_or(t0);
                        ev.push(Event::LeftZone { t_s: t0, id: o.id, zone: z.name.clone(), stayed_s: t0 - entered });
                    }
                }
                if a.zones_now[k] && z.kind == ZoneKind::Feeding {
                    a.last_feeding_s = t_s;
                    a.feeding_alerted = false;
                }
            }
            let hours = (t_s - a.last_feeding_s) / 3600.0;
            if hours > s.max_hours_without_feeding && !a.feeding_alerted {
                a.feeding_alerted = true;
                ev.push(Event::NoFeeding { t_s, id: o.id, hours });
            }
        }
        // A new id born within its own box of where another was last backed by a detection
        // (or is now) takes over from the nearest such, as far as counting goes: the tracker
        // lost that animal and found it again under a new id. Should the other be matched to a
        // detection again, it counts again.
        for (id, x, y) in arrived {
            let near = self
                .animals
                .values_mut()
                .filter(|a| a.id != id && !a.replaced && a.matches > 0 && a.holds((x, y)))
                .min_by(|a, b| {
                    let d = |a: &Animal| (a.matched_pos.0 - x).powi(2) + (a.matched_pos.1 - y).powi(2);
                    d(a).total_cmp(&d(b))
                });
            if let Some(a) = near {
                a.replace_by(id, t_s);
            }
        }
        // An id that counts again after it was replaced took its animal back from the newer id
        // when that one is where it is and no detection backs it now: the tracker held one
        // animal under two ids in turn (a cow lying down changes its box at once, and a new id
        // is born beside the old track), so only one of them counts. Both backed by detections
        // in one list, they are two animals.
        for (id, by) in taken_back {
            let backed_now = seen.iter().any(|o| o.id == by && o.matched);
            let taken = match (self.animals.get(&id), self.animals.get(&by)) {
                (Some(a), Some(b)) => !backed_now && !b.replaced && a.holds(b.matched_pos),
                _ => false,
            };
            if let (true, Some(b)) = (taken, self.animals.get_mut(&by)) {
                b.replace_by(id, t_s);
            }
        }
        let gone: Vec<u64> =
            self.animals.values().filter(|a| t_s - a.last_seen_s > s.gone_after_s).map(|a| a.id).collect();
        for id in gone {
            if let Some(a) = self.animals.remove(&id) {
                self.zone_entered.retain(|(i, _), _| *i != id);
                ev.push(Event::Gone { t_s, animal: Box::new(a) });
            }
        }
        ev
    }

    /// A new stream of track lists (a restarted detector or daemon: its ids start at 1 again
    /// and name other animals): every open record is closed, with its final record as a
    /// `Gone` event, so that no new id is added to an old animal's record.
    pub fn new_stream(&mut self, t_s: f64) -> Vec<Event> {
        self.zone_entered.clear();
        self.last_t = None;
        std::mem::take(&mut self.animals).into_values().map(|a| Event::Gone { t_s, animal: Box::new(a) }).collect()
    }

    /// Whether `a` counts as present at `t_s`: backed by a detection within `present_s`, in at
    /// least two lists (one list's match is as likely a false detection as an animal), and not
    /// replaced by a newer id. A weak track's box is the tracker's guess, which may drift off
    /// its animal while a new id takes the animal over, so it does not keep an id present.
    fn present(&self, a: &Animal, t_s: f64) -> bool {
        a.matches >= 2 && t_s - a.last_matched_s <= self.settings.present_s && !a.replaced
    }

    /// The herd now: the animals present (backed by a detection within `present_s`), how many of them lie,
    /// and how many are in each zone; every open record is in `per_animal`.
    pub fn summary(&self, t_s: f64) -> HerdSummary {
        let mut occ = BTreeMap::new();
        for z in &self.settings.zones {
            occ.insert(z.name.clone(), 0);
        }
        let (mut present, mut lying) = (0, 0);
        for a in self.animals.values().filter(|a| self.present(a, t_s)) {
            present += 1;
            if a.lying_since.is_some() {
                lying += 1;
            }
            for (k, z) in self.settings.zones.iter().enumerate() {
                if a.zones_now.get(k).copied().unwrap_or(false) {
                    *occ.get_mut(&z.name).expect("zone listed") += 1;
                }
            }
        }
        HerdSummary {
            t_s,
            animals: present,
            followed: self.animals.len(),
            lying_now: lying,
            zone_occupancy: occ,
            per_animal: self.animals.values().cloned().collect(),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The record of animal `id`, if it is being followed.
    pub fn animal(&self, id: u64) -> Option<&Animal> {
        self.animals.get(&id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> Settings {
        Settings {
            max_lying_minutes: 0.5,
            max_hours_without_feeding: 0.01,
            zones: vec![
                Zone {
                    name: "feed".into(),
                    kind: ZoneKind::Feeding,
                    polygon: vec![[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]],
                },
                Zone {
                    name: "water".into(),
                    kind: ZoneKind::Water,
                    polygon: vec![[200.0, 0.0], [300.0, 0.0], [250.0, 100.0]],
                },
            ],
            ..Default::default()
        }
    }

    #[test]
    fn point_in_polygon() {
        let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        assert!(inside(&sq, 5.0, 5.0));
        assert!(!inside(&sq, 15.0, 5.0));
        let tri = [[200.0, 0.0], [300.0, 0.0], [250.0, 100.0]];
        assert!(inside(&tri, 250.0, 50.0));
        assert!(!inside(&tri, 210.0, 90.0));
    }

    #[test]
    fn accounts_time_zones_distance_and_alerts() {
        let mut m = Monitor::new(settings()).unwrap();
        let mut events = Vec::new();
        // 60 s at 1 Hz: standing in the feeding zone, then walking 100 px to x = 150 (leaving
        // the zone at x = 100), then lying outside every zone from t = 21. Time between lists
        // counts for the state shown in the later list; zone time for the zone of the earlier.
        for t in 0..=60 {
            let (x, class) = match t {
                0..=10 => (50.0, 1),
                11..=20 => (50.0 + 10.0 * (t - 10) as f64, 1),
                _ => (150.0, 2),
            };
            events.extend(
                m.update(t as f64, &[Sighting { id: 7, x, y: 50.0, w: 20.0, h: 20.0, class_id: class, matched: true }]),
            );
        }
        let a = m.animal(7).unwrap();
        assert!((a.standing_s - 20.0).abs() < 1e-9, "{}", a.standing_s);
        assert!((a.lying_s - 40.0).abs() < 1e-9, "{}", a.lying_s);
        assert!((a.zone_s["feed"] - 15.0).abs() < 1e-9, "{:?}", a.zone_s);
        assert!((a.distance_px - 100.0).abs() < 1e-9);
        assert_eq!(a.feeding_visits, 1);
        assert!(events.iter().any(|e| matches!(e, Event::LeftZone { zone, .. } if zone == "feed")));
        assert!(events.iter().any(|e| matches!(e, Event::LyingTooLong { id: 7, .. })));
        assert!(events.iter().any(|e| matches!(e, Event::NoFeeding { id: 7, .. })));
        let s = m.summary(60.0);
        assert_eq!((s.animals, s.lying_now), (1, 1));
        // Unseen for longer than gone_after_s: the record closes.
        let ev = m.update(200.0, &[]);
        assert!(matches!(&ev[0], Event::Gone { animal, .. } if animal.id == 7));
        assert_eq!(m.summary(200.0).animals, 0);
    }

    #[test]
    fn a_box_on_a_zone_edge_does_not_flicker() {
        let mut m = Monitor::new(settings()).unwrap();
        let mut events = Vec::new();
        // 10 Hz, jittering across the feeding zone's edge at x = 100 for 5 s, then inside.
        for k in 0..100 {
            let x = if k < 50 {
                if k % 2 == 0 {
                    99.0
                } else {
                    101.0
                }
            } else {
                50.0
            };
            events.extend(m.update(
                k as f64 / 10.0,
                &[Sighting { id: 1, x, y: 50.0, w: 20.0, h: 20.0, class_id: 1, matched: true }],
            ));
        }
        let zone_events: Vec<&Event> =
            events.iter().filter(|e| matches!(e, Event::EnteredZone { .. } | Event::LeftZone { .. })).collect();
        assert_eq!(zone_events.len(), 1, "{zone_events:?}");
        assert!(matches!(zone_events[0], Event::EnteredZone { t_s, .. } if (*t_s - 5.0).abs() < 1e-9));
    }

    #[test]
    fn only_animals_seen_lately_are_present() {
        let mut m = Monitor::new(Settings { pixels_per_metre: Some(50.0), ..settings() }).unwrap();
        // The tracker replaced id 1 by id 2 at 5 s, where 1 was last seen: one animal, two
        // records for a while.
        for k in 0..=100 {
            let t = k as f64 / 10.0;
            let id = if t < 5.0 { 1 } else { 2 };
            m.update(t, &[Sighting { id, x: 400.0 + 10.0 * t, y: 50.0, w: 20.0, h: 20.0, class_id: 1, matched: true }]);
        }
        let s = m.summary(10.0);
        assert_eq!((s.animals, s.followed), (1, 2));
        let a = m.animal(2).unwrap();
        assert!((a.distance_m.unwrap() - 50.0 / 50.0).abs() < 1e-6, "{:?}", a.distance_m);
    }

    /// A 20-pixel standing animal at (x, 50), backed by a detection or not.
    fn at(id: u64, x: f64, matched: bool) -> Sighting {
        Sighting { id, x, y: 50.0, w: 20.0, h: 20.0, class_id: 1, matched }
    }

    #[test]
    fn only_ids_backed_by_detections_count() {
        let mut m = Monitor::new(settings()).unwrap();
        // Id 1 loses its animal at 1 s and drifts on as a weak track; id 2 takes the animal
        // over at 1.5 s where 1 was last matched; id 3 is one false detection at 1.9 s.
        for k in 0..=20 {
            let t = k as f64 / 10.0;
            let mut seen = vec![at(1, 100.0 + if t < 1.0 { 0.0 } else { 30.0 * (t - 1.0) }, t < 1.0)];
            if t >= 1.5 {
                seen.push(at(2, 105.0, true));
            }
            if k == 19 {
                seen.push(at(3, 300.0, true));
            }
            m.update(t, &seen);
        }
        let s = m.summary(2.0);
        assert_eq!((s.animals, s.followed), (1, 3));
        // Matched once more, id 1 may have picked up a false detection; matched in a second
        // list soon after, it is an animal of its own after all.
        m.update(2.1, &[at(1, 200.0, true), at(2, 105.0, true)]);
        assert_eq!(m.summary(2.1).animals, 1);
        m.update(2.2, &[at(1, 201.0, true), at(2, 105.0, true)]);
        assert_eq!(m.summary(2.2).animals, 2);
    }

    #[test]
    fn two_ids_taking_turns_on_one_animal_count_once() {
        let mut m = Monitor::new(settings()).unwrap();
        // Id 1 follows the animal; from 1 s the detections go to a new id 2 beside it (1 is
        // weak), from 2 s back to 1 (2 is weak), from 3 s to 2 again: one animal throughout.
        for k in 0..=40 {
            let t = k as f64 / 10.0;
            let first = !(1.0..2.0).contains(&t) && t < 3.0;
            let mut seen = vec![at(1, 100.0, first)];
            if t >= 1.0 {
                seen.push(at(2, 104.0, !first));
            }
            m.update(t, &seen);
            // (An id counts from its second match, so the first list of a hand-over has none.)
            if k > 0 && k != 10 {
                assert_eq!(m.summary(t).animals, 1, "at {t} s");
            }
        }
        // Backed by detections in one list, they are two animals side by side.
        m.update(4.1, &[at(1, 100.0, true), at(2, 104.0, true)]);
        m.update(4.2, &[at(1, 100.0, true), at(2, 104.0, true)]);
        assert_eq!(m.summary(4.2).animals, 2);
    }

    #[test]
    fn a_new_stream_closes_every_record() {
        let mut m = Monitor::new(settings()).unwrap();
        let at = |id, x| Sighting { id, x, y: 50.0, w: 20.0, h: 20.0, class_id: 1, matched: true };
        for k in 0..10 {
            m.update(k as f64 / 10.0, &[at(1, 100.0), at(2, 300.0)]);
        }
        let gone = m.new_stream(1.0);
        assert_eq!(gone.len(), 2);
        assert!(gone.iter().all(|e| matches!(e, Event::Gone { .. })));
        // Id 1 of the new stream is another animal: a record of its own, from this list on.
        m.update(1.1, &[at(1, 600.0)]);
        let s = m.summary(1.1);
        assert_eq!(s.followed, 1);
        assert_eq!(s.per_animal[0].first_seen_s, 1.1);
        assert_eq!(s.per_animal[0].distance_px, 0.0);
    }

    #[test]
    fn bad_settings_are_refused() {
        let mut s = settings();
        s.zones[0].polygon.truncate(2);
        assert!(Monitor::new(s).unwrap_err().to_string().contains("at least 3"));
        let s = Settings { max_lying_minutes: 0.0, ..settings() };
        assert!(Monitor::new(s).is_err());
    }
}
