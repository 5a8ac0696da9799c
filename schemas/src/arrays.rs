//! Builders and readers for the nested column shapes every table shares: polylines as
//! `List<FixedSizeList<Float64, N>>`, id lists as `List<Int64>`, per-step series as `List<T>`.
//!
//! Columns are assembled from flat value buffers plus offsets rather than element by element,
//! which keeps writes of large tables cheap.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, Int64Array, ListArray, RecordBatch,
    StringArray, UInt32Array,
};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Field, FieldRef};

use crate::SchemaError;

/// The child field of every list column (`item`, nullable), as arrow and pyarrow name it.
pub fn item_field(data_type: DataType, nullable: bool) -> FieldRef {
    Arc::new(Field::new("item", data_type, nullable))
}

/// `FixedSizeList<Float64, n>`: one point of `n` coordinates.
pub fn point_type(n: i32) -> DataType {
    DataType::FixedSizeList(item_field(DataType::Float64, false), n)
}

/// `List<FixedSizeList<Float64, n>>`: a polyline or polygon ring.
pub fn polyline_type(n: i32) -> DataType {
    DataType::List(item_field(point_type(n), false))
}

/// `List<item>`.
pub fn list_type(item: DataType) -> DataType {
    DataType::List(item_field(item, false))
}

fn offsets(lengths: impl IntoIterator<Item = usize>) -> OffsetBuffer<i32> {
    OffsetBuffer::from_lengths(lengths)
}

/// A `List<FixedSizeList<Float64, N>>` column from one point list per row.
pub fn polyline_array<const N: usize>(rows: &[&[[f64; N]]]) -> ArrayRef {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().flatten().copied()).collect();
    let points = FixedSizeListArray::new(
        item_field(DataType::Float64, false),
        N as i32,
        Arc::new(Float64Array::from(flat)),
        None,
    );
    Arc::new(ListArray::new(
        item_field(point_type(N as i32), false),
        offsets(rows.iter().map(|r| r.len())),
        Arc::new(points),
        None,
    ))
}

/// A `List<Int64>` column.
pub fn i64_list_array(rows: &[&[i64]]) -> ArrayRef {
    let flat: Vec<i64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Arc::new(ListArray::new(
        item_field(DataType::Int64, false),
        offsets(rows.iter().map(|r| r.len())),
        Arc::new(Int64Array::from(flat)),
        None,
    ))
}

/// A `List<Float64>` column.
pub fn f64_list_array(rows: &[&[f64]]) -> ArrayRef {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Arc::new(ListArray::new(
        item_field(DataType::Float64, false),
        offsets(rows.iter().map(|r| r.len())),
        Arc::new(Float64Array::from(flat)),
        None,
    ))
}

/// A `List<Boolean>` column.
pub fn bool_list_array(rows: &[&[bool]]) -> ArrayRef {
    let flat: Vec<bool> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Arc::new(ListArray::new(
        item_field(DataType::Boolean, false),
        offsets(rows.iter().map(|r| r.len())),
        Arc::new(BooleanArray::from(flat)),
        None,
    ))
}

/// A `List<Float32>` column.
pub fn f32_list_array(rows: &[&[f32]]) -> ArrayRef {
    let flat: Vec<f32> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Arc::new(ListArray::new(
        item_field(DataType::Float32, false),
        offsets(rows.iter().map(|r| r.len())),
        Arc::new(Float32Array::from(flat)),
        None,
    ))
}

/// Typed access to the columns of a batch, with errors that name the table and column.
pub struct Columns<'a> {
    pub table: &'static str,
    pub batch: &'a RecordBatch,
}

impl<'a> Columns<'a> {
    pub fn new(table: &'static str, batch: &'a RecordBatch) -> Self {
        Self { table, batch }
    }

    fn missing(&self, name: &str) -> SchemaError {
        SchemaError::Column { table: self.table, column: name.to_string() }
    }

    fn column<T: 'static>(&self, name: &str) -> Result<&'a T, SchemaError> {
        self.batch.column_by_name(name).and_then(|c| c.as_any().downcast_ref::<T>()).ok_or_else(|| self.missing(name))
    }

    pub fn str(&self, name: &str) -> Result<&'a StringArray, SchemaError> {
        self.column(name)
    }
    pub fn f64(&self, name: &str) -> Result<&'a Float64Array, SchemaError> {
        self.column(name)
    }
    pub fn i64(&self, name: &str) -> Result<&'a Int64Array, SchemaError> {
        self.column(name)
    }
    pub fn u32(&self, name: &str) -> Result<&'a UInt32Array, SchemaError> {
        self.column(name)
    }
    pub fn bool(&self, name: &str) -> Result<&'a BooleanArray, SchemaError> {
        self.column(name)
    }
    pub fn list(&self, name: &str) -> Result<&'a ListArray, SchemaError> {
        self.column(name)
    }

    /// Reads a `List<FixedSizeList<Float64, N>>` column into one point list per row.
    pub fn polylines<const N: usize>(&self, name: &str) -> Result<Vec<Vec<[f64; N]>>, SchemaError> {
        let list = self.list(name)?;
        read_polylines::<N>(list).ok_or_else(|| self.missing(name))
    }

    pub fn i64_lists(&self, name: &str) -> Result<Vec<Vec<i64>>, SchemaError> {
        let list = self.list(name)?;
        read_lists::<Int64Array, i64>(list, |a, i| a.value(i)).ok_or_else(|| self.missing(name))
    }

    pub fn f64_lists(&self, name: &str) -> Result<Vec<Vec<f64>>, SchemaError> {
        let list = self.list(name)?;
        read_lists::<Float64Array, f64>(list, |a, i| a.value(i)).ok_or_else(|| self.missing(name))
    }

    pub fn f32_lists(&self, name: &str) -> Result<Vec<Vec<f32>>, SchemaError> {
        let list = self.list(name)?;
        read_lists::<Float32Array, f32>(list, |a, i| a.value(i)).ok_or_else(|| self.missing(name))
    }

    pub fn bool_lists(&self, name: &str) -> Result<Vec<Vec<bool>>, SchemaError> {
        let list = self.list(name)?;
        read_lists::<BooleanArray, bool>(list, |a, i| a.value(i)).ok_or_else(|| self.missing(name))
    }
}

/// Reads a `List<FixedSizeList<Float64, N>>` array; `None` when the shape differs.
pub fn read_polylines<const N: usize>(list: &ListArray) -> Option<Vec<Vec<[f64; N]>>> {
    let points = list.values().as_any().downcast_ref::<FixedSizeListArray>()?;
    if points.value_length() != N as i32 {
        return None;
    }
    let coords = points.values().as_any().downcast_ref::<Float64Array>()?;
    let base = points.offset();
    let offs = list.value_offsets();
    Some(
        (0..list.len())
            .map(|row| {
                (offs[row] as usize..offs[row + 1] as usize)
                    .map(|p| std::array::from_fn(|c| coords.value((base + p) * N + c)))
                    .collect()
            })
            .collect(),
    )
}

/// Reads a `List<T>` array with a value accessor; `None` when the child type differs.
pub fn read_lists<A: Array + 'static, T>(list: &ListArray, value: impl Fn(&A, usize) -> T) -> Option<Vec<Vec<T>>> {
    let values = list.values().as_any().downcast_ref::<A>()?;
    let offs = list.value_offsets();
    Some(
        (0..list.len())
            .map(|row| (offs[row] as usize..offs[row + 1] as usize).map(|i| value(values, i)).collect())
            .collect(),
    )
}
