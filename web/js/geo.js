// ENU metres around a home point <-> latitude/longitude on the WGS-84 ellipsoid.
//
// The server's positions are local East-North-Up metres around the mission's home
// (DESIGN 2). The page converts them for the map through Earth-centred coordinates, as
// the server's geodesy (pymap3d) does, rather than with a flat-earth shortcut whose
// error grows as the square of the distance (a metre at 4 km). The height of a point
// matters only at the centimetre level for display; it is 0 unless given.

const A_M = 6378137.0; // WGS-84 semi-major axis
const F = 1 / 298.257223563; // WGS-84 flattening
const B_M = A_M * (1 - F);
const E2 = F * (2 - F); // first eccentricity squared
const EP2 = E2 / (1 - E2); // second eccentricity squared
const DEG = Math.PI / 180;

function ecefOf(latDeg, lonDeg, h) {
  const lat = latDeg * DEG;
  const lon = lonDeg * DEG;
  const s = Math.sin(lat);
  const n = A_M / Math.sqrt(1 - E2 * s * s);
  return [(n + h) * Math.cos(lat) * Math.cos(lon), (n + h) * Math.cos(lat) * Math.sin(lon), (n * (1 - E2) + h) * s];
}

/** Latitude, longitude (deg) of an Earth-centred point (Bowring, refined twice: < 1 mm). */
function geodeticOf(x, y, z) {
  const lon = Math.atan2(y, x);
  const p = Math.hypot(x, y);
  let lat = Math.atan2(z, p * (1 - E2));
  for (let i = 0; i < 3; i += 1) {
    const beta = Math.atan2((1 - F) * Math.sin(lat), Math.cos(lat));
    lat = Math.atan2(z + EP2 * B_M * Math.sin(beta) ** 3, p - E2 * A_M * Math.cos(beta) ** 3);
  }
  return [lat / DEG, lon / DEG];
}

/** A converter for one home: `toLatLng(e, n, u = 0)` -> [lat, lon], `toEnu(lat, lon)` -> [e, n]. */
export function tangentPlane(home) {
  const lat0 = home.latitude_deg * DEG;
  const lon0 = home.longitude_deg * DEG;
  const h0 = home.altitude_amsl_m || 0;
  const [x0, y0, z0] = ecefOf(home.latitude_deg, home.longitude_deg, h0);
  const sl = Math.sin(lat0);
  const cl = Math.cos(lat0);
  const so = Math.sin(lon0);
  const co = Math.cos(lon0);
  return {
    toLatLng(e, n, u = 0) {
      const x = x0 - so * e - sl * co * n + cl * co * u;
      const y = y0 + co * e - sl * so * n + cl * so * u;
      const z = z0 + cl * n + sl * u;
      return geodeticOf(x, y, z);
    },
    toEnu(lat, lon, h = h0) {
      const [x, y, z] = ecefOf(lat, lon, h);
      const dx = x - x0;
      const dy = y - y0;
      const dz = z - z0;
      return [-so * dx + co * dy, -sl * co * dx - sl * so * dy + cl * dz];
    },
  };
}

/** Horizontal distance in metres between two lat/lon points (in the plane of the first). */
export function distanceM(a, b) {
  const plane = tangentPlane({ latitude_deg: a[0], longitude_deg: a[1] });
  const [e, n] = plane.toEnu(b[0], b[1]);
  return Math.hypot(e, n);
}

/** Round a coordinate to 1e-7 degree (about a centimetre), as mission files keep them. */
export function roundDeg(x) {
  return Math.round(x * 1e7) / 1e7;
}

// Standard gravity is the server's (GET /api/server `gravity_m_s2`, gcs.core.units),
// given once at startup by useGravity: the page keeps no copy of it.
export let GRAVITY_M_S2 = NaN;

export function useGravity(g_m_s2) {
  if (Number.isFinite(g_m_s2) && g_m_s2 > 0) GRAVITY_M_S2 = g_m_s2;
}

/** Bank angle (deg) of a coordinated turn of curvature `kappa` (1/m) at airspeed `v`. */
export function bankDeg(kappa, v) {
  return Math.atan((v * v * Math.abs(kappa)) / GRAVITY_M_S2) / DEG;
}

/**
 * The ground speed (m/s) a mission's turns are planned at: cruise plus the wind it is
 * planned for (`plan_wind_m_s`, left out in still air), the worst case, downwind.
 */
export function turnSpeedMS(settings) {
  return settings.cruise_airspeed_m_s + (Number(settings.plan_wind_m_s) || 0);
}

/** Curvature (1/m) the bank limit allows at airspeed `v`: g tan(phi) / V^2. */
export function kappaOfBank(bankLimitDeg, v) {
  return (GRAVITY_M_S2 * Math.tan(bankLimitDeg * DEG)) / (v * v);
}
