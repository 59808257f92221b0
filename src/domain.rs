//! What an evaluation is, stated once for the server: the limb and the methodology (the core's
//! types) and the seven maxima it records, with everything the store, the pages and the demo need
//! to know about each one. A new measure is a new [`Measure`] variant with its row in
//! `Measure::facts` (plus its column in a migration); the tables, filters, detail page, queries
//! and serde names follow from it.

use std::fmt;
use std::ops::{Index, IndexMut};

use serde::de::{self, IgnoredAny, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub use bioglove_core::Limb;
pub use bioglove_core::session::{EvaluationRecord, Methodology};

/// The unit a measure is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Angles, degrees.
    Degrees,
    /// Rigidity improvement, percent.
    Percent,
}

impl Unit {
    /// The symbol shown after a value.
    pub const fn symbol(self) -> &'static str {
        match self {
            Unit::Degrees => "°",
            Unit::Percent => "%",
        }
    }
}

/// One maximum an evaluation records (SPEC §6), in the tables' column order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// Maximum flexion.
    Flexion,
    /// Maximum extension.
    Extension,
    /// Maximum pronation.
    Pronation,
    /// Maximum supination.
    Supination,
    /// Maximum radial deviation.
    RadialDeviation,
    /// Maximum ulnar deviation.
    UlnarDeviation,
    /// Maximum rigidity improvement.
    RigidityImprovement,
}

/// The names and unit of a measure.
struct Facts {
    /// Column and API field name (SPEC §6).
    field: &'static str,
    /// Column header and label.
    label: &'static str,
    /// Query parameter of the table filter "at least this much".
    min_param: &'static str,
    unit: Unit,
}

impl Measure {
    /// Every measure, in column order (the order of the variants).
    pub const ALL: [Measure; 7] = [
        Measure::Flexion,
        Measure::Extension,
        Measure::Pronation,
        Measure::Supination,
        Measure::RadialDeviation,
        Measure::UlnarDeviation,
        Measure::RigidityImprovement,
    ];

    /// How many there are.
    pub const COUNT: usize = Measure::ALL.len();

    const fn facts(self) -> Facts {
        use Unit::{Degrees, Percent};
        let (field, label, min_param, unit) = match self {
            Measure::Flexion => ("max_flexion", "Flexion", "min_flexion", Degrees),
            Measure::Extension => ("max_extension", "Extension", "min_extension", Degrees),
            Measure::Pronation => ("max_pronation", "Pronation", "min_pronation", Degrees),
            Measure::Supination => ("max_supination", "Supination", "min_supination", Degrees),
            Measure::RadialDeviation => {
                ("max_radial_deviation", "Radial dev.", "min_radial", Degrees)
            }
            Measure::UlnarDeviation => ("max_ulnar_deviation", "Ulnar dev.", "min_ulnar", Degrees),
            Measure::RigidityImprovement => (
                "max_rigidity_improvement",
                "Rigidity impr.",
                "min_rigidity",
                Percent,
            ),
        };
        Facts {
            field,
            label,
            min_param,
            unit,
        }
    }

    /// Position in [`Measure::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The column of the `evaluations` table.
    pub const fn column(self) -> &'static str {
        self.facts().field
    }

    /// The field name in uploads and exports (SPEC §6); the same as the column.
    pub const fn field(self) -> &'static str {
        self.facts().field
    }

    /// The short label of table headers and filters (`Radial dev.`).
    pub const fn label(self) -> &'static str {
        self.facts().label
    }

    /// The query parameter of the evaluation tables' minimum filter (`min_radial`).
    pub const fn min_param(self) -> &'static str {
        self.facts().min_param
    }

    /// Degrees or percent.
    pub const fn unit(self) -> Unit {
        self.facts().unit
    }

    /// The measure whose [`field`](Measure::field) is `name`.
    pub fn from_field(name: &str) -> Option<Measure> {
        Measure::ALL.into_iter().find(|m| m.field() == name)
    }

    /// Its value in the core's finished record.
    pub fn of_record(self, r: &EvaluationRecord) -> f64 {
        match self {
            Measure::Flexion => r.max_flexion,
            Measure::Extension => r.max_extension,
            Measure::Pronation => r.max_pronation,
            Measure::Supination => r.max_supination,
            Measure::RadialDeviation => r.max_radial_deviation,
            Measure::UlnarDeviation => r.max_ulnar_deviation,
            Measure::RigidityImprovement => r.max_rigidity_improvement,
        }
    }
}

/// One value per measure, indexed by [`Measure`].
///
/// Serialized as a map keyed by the API field names (`{"max_flexion": 62.5, …}`), so that
/// `#[serde(flatten)]` gives a record its SPEC §6 fields; unknown keys are ignored when reading
/// (they belong to the enclosing record) and a key sent twice is an error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ByMeasure<T>([T; Measure::COUNT]);

/// The maxima of an evaluation; `None` where a movement was not measured.
pub type Measures = ByMeasure<Option<f64>>;

impl<T> ByMeasure<T> {
    /// A map with `f(measure)` for each measure.
    pub fn from_fn(mut f: impl FnMut(Measure) -> T) -> Self {
        ByMeasure(std::array::from_fn(|i| f(Measure::ALL[i])))
    }

    /// Like [`ByMeasure::from_fn`], stopping at the first error.
    pub fn try_from_fn<E>(mut f: impl FnMut(Measure) -> Result<T, E>) -> Result<Self, E>
    where
        T: Default,
    {
        let mut out = ByMeasure::<T>::default();
        for m in Measure::ALL {
            out[m] = f(m)?;
        }
        Ok(out)
    }

    /// The measures with their values, in column order.
    pub fn iter(&self) -> impl Iterator<Item = (Measure, &T)> {
        Measure::ALL.into_iter().zip(&self.0)
    }

    /// The values, in column order.
    pub fn values(&self) -> impl Iterator<Item = &T> {
        self.0.iter()
    }

    /// A map of `f(value)`.
    pub fn map<U>(self, f: impl FnMut(T) -> U) -> ByMeasure<U> {
        ByMeasure(self.0.map(f))
    }

    /// Reads a map whose keys are `key(measure)`: [`Deserialize`] uses the API field names,
    /// a query string may use others (see [`Measure::min_param`]). Missing keys get the default.
    pub fn deserialize_keyed<'de, D>(
        d: D,
        key: fn(Measure) -> &'static str,
    ) -> Result<Self, D::Error>
    where
        D: Deserializer<'de>,
        T: Deserialize<'de> + Default,
    {
        struct Keyed<T> {
            key: fn(Measure) -> &'static str,
            out: std::marker::PhantomData<T>,
        }
        impl<'de, T: Deserialize<'de> + Default> Visitor<'de> for Keyed<T> {
            type Value = ByMeasure<T>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a map of measures")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = ByMeasure::<T>::default();
                let mut seen = [false; Measure::COUNT];
                while let Some(name) = map.next_key::<String>()? {
                    match Measure::ALL.into_iter().find(|&m| (self.key)(m) == name) {
                        Some(m) if seen[m.index()] => {
                            return Err(de::Error::duplicate_field((self.key)(m)));
                        }
                        Some(m) => {
                            seen[m.index()] = true;
                            out[m] = map.next_value()?;
                        }
                        None => {
                            map.next_value::<IgnoredAny>()?;
                        }
                    }
                }
                Ok(out)
            }
        }
        d.deserialize_map(Keyed {
            key,
            out: std::marker::PhantomData,
        })
    }
}

impl Measures {
    /// The maxima of the core's finished record; a value that is not finite is not a measurement.
    pub fn from_record(r: &EvaluationRecord) -> Self {
        ByMeasure::from_fn(|m| Some(m.of_record(r)).filter(|v| v.is_finite()))
    }
}

impl<T> Index<Measure> for ByMeasure<T> {
    type Output = T;
    fn index(&self, m: Measure) -> &T {
        &self.0[m.index()]
    }
}

impl<T> IndexMut<Measure> for ByMeasure<T> {
    fn index_mut(&mut self, m: Measure) -> &mut T {
        &mut self.0[m.index()]
    }
}

impl<T> From<[T; Measure::COUNT]> for ByMeasure<T> {
    /// Values in [`Measure::ALL`] order.
    fn from(values: [T; Measure::COUNT]) -> Self {
        ByMeasure(values)
    }
}

impl<T: Serialize> Serialize for ByMeasure<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(Measure::COUNT))?;
        for (m, v) in self.iter() {
            map.serialize_entry(m.field(), v)?;
        }
        map.end()
    }
}

impl<'de, T: Deserialize<'de> + Default> Deserialize<'de> for ByMeasure<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        ByMeasure::deserialize_keyed(d, Measure::field)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_is_in_variant_order_and_names_are_unique() {
        for (i, m) in Measure::ALL.into_iter().enumerate() {
            assert_eq!(m.index(), i);
            assert_eq!(Measure::from_field(m.field()), Some(m));
            assert_eq!(
                m.field(),
                format!("max_{}", serde_json::to_value(m).unwrap().as_str().unwrap())
            );
        }
        let mut params: Vec<_> = Measure::ALL.iter().map(|m| m.min_param()).collect();
        params.sort_unstable();
        params.dedup();
        assert_eq!(params.len(), Measure::COUNT);
        assert_eq!(Measure::RigidityImprovement.unit().symbol(), "%");
    }

    #[test]
    fn measures_serialize_with_the_spec_field_names_and_flatten_into_a_record() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct Upload {
            patient_id: String,
            #[serde(flatten)]
            measures: Measures,
            limb: Limb,
        }
        let mut measures = Measures::default();
        measures[Measure::Flexion] = Some(62.5);
        measures[Measure::RigidityImprovement] = Some(0.0);
        let u = Upload {
            patient_id: "P-1".into(),
            measures,
            limb: Limb::Left,
        };
        let json = serde_json::to_value(&u).unwrap();
        assert_eq!(json["max_flexion"], 62.5);
        assert_eq!(json["max_extension"], serde_json::Value::Null);
        assert_eq!(json["max_rigidity_improvement"], 0.0);
        assert_eq!(json["limb"], "left");
        assert_eq!(serde_json::from_value::<Upload>(json).unwrap(), u);
        // A missing measure was not measured; a repeated one is refused.
        let m: Measures = serde_json::from_str(r#"{"max_pronation": 80}"#).unwrap();
        assert_eq!(m[Measure::Pronation], Some(80.0));
        assert_eq!(m[Measure::Flexion], None);
        let twice = serde_json::from_str::<Measures>(r#"{"max_flexion": 1, "max_flexion": 2}"#);
        assert!(twice.unwrap_err().to_string().contains("duplicate field"));
    }

    #[test]
    fn a_core_record_gives_its_finite_maxima() {
        let r = EvaluationRecord {
            patient_id: "P".into(),
            date_time: 0,
            max_flexion: 70.0,
            max_extension: 60.0,
            max_pronation: 80.0,
            max_supination: 85.0,
            max_radial_deviation: 20.0,
            max_ulnar_deviation: f64::NAN,
            max_rigidity_improvement: 40.0,
            limb: Limb::Right,
            methodology: Methodology::Passive,
            client_uuid: "u".into(),
        };
        let m = Measures::from_record(&r);
        assert_eq!(m[Measure::Supination], Some(85.0));
        assert_eq!(m[Measure::UlnarDeviation], None);
        assert_eq!(m.values().flatten().count(), 6);
    }
}
