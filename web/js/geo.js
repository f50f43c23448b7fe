// ENU metres around a home point <-> latitude/longitude, for display only.
//
// A local tangent-plane approximation (WGS-84 radii of curvature at home): within a
// few kilometres of home it is off by centimetres to decimetres, which is invisible
// on the map. The mission itself is always stored in latitude/longitude, and the
// server's exact geodesy (pymap3d) is what plans and flies it.

const A_M = 6378137.0; // WGS-84 semi-major axis
const E2 = 6.69437999014e-3; // WGS-84 first eccentricity squared
const DEG = Math.PI / 180;

function radii(latDeg) {
  const s = Math.sin(latDeg * DEG);
  const w = 1 - E2 * s * s;
  const north = (A_M * (1 - E2)) / (w * Math.sqrt(w)); // meridian radius
  const east = A_M / Math.sqrt(w); // prime vertical radius
  return { north, east: east * Math.cos(latDeg * DEG) };
}

/** A converter for one home: `toLatLng([e, n])` and `toEnu(lat, lon)` -> [e, n]. */
export function tangentPlane(home) {
  const lat0 = home.latitude_deg;
  const lon0 = home.longitude_deg;
  const r = radii(lat0);
  return {
    toLatLng(e, n) {
      return [lat0 + n / r.north / DEG, lon0 + e / r.east / DEG];
    },
    toEnu(lat, lon) {
      return [(lon - lon0) * DEG * r.east, (lat - lat0) * DEG * r.north];
    },
  };
}

/** Distance in metres between two lat/lon points (same approximation, around the first). */
export function distanceM(a, b) {
  const plane = tangentPlane({ latitude_deg: a[0], longitude_deg: a[1] });
  const [e, n] = plane.toEnu(b[0], b[1]);
  return Math.hypot(e, n);
}

/** Round a coordinate to 1e-7 degree (about a centimetre), as mission files keep them. */
export function roundDeg(x) {
  return Math.round(x * 1e7) / 1e7;
}

export const GRAVITY_M_S2 = 9.80665;

/** Bank angle (deg) of a coordinated turn of curvature `kappa` (1/m) at airspeed `v`. */
export function bankDeg(kappa, v) {
  return Math.atan((v * v * Math.abs(kappa)) / GRAVITY_M_S2) / DEG;
}

/** Curvature (1/m) the bank limit allows at airspeed `v`: g tan(phi) / V^2. */
export function kappaOfBank(bankLimitDeg, v) {
  return (GRAVITY_M_S2 * Math.tan(bankLimitDeg * DEG)) / (v * v);
}
