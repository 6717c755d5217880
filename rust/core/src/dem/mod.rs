//! The particles (docs/method.md §1): their state ([`particles`]), materials and the pair
//! laws between them ([`material`]), the contact law's kernel ([`contact`]) and the rows it
//! reads ([`contact_rows`]), the neighbour search ([`neighbor`]), and the stages of a DEM step
//! in the order they run: half kick and drift ([`integrate`]), pairs ([`pairs`]), wall
//! contacts ([`wall_contacts`]), gather and second half kick ([`gather`]).

pub mod contact;
pub mod contact_rows;
pub mod gather;
pub mod integrate;
pub mod material;
pub mod neighbor;
pub mod pairs;
pub mod particles;
pub mod wall_contacts;
